"""Turn the Franka Emika Panda excitation recording of Gaz et al. (2019) into an nldob log, from a clone.

The repository https://github.com/marcocognetti/FrankaEmikaPandaDynModel (C. Gaz, M. Cognetti, A. Oliva,
"Dynamic Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
Penalty-Based Optimization", IEEE RA-L 2019; GNU GPL 3.0) holds the contact-free excitation run its
identification was made from, logged on a real Panda: ``matlab/data/Exciting_Traj/Trajectory_1/rbt_log/``
``exciting_traj_{time,positions,velocity,torques}.txt``, one number a line, the joint values of a sample
one after the other (seven a sample; about 21 s, 20 544 samples at the robot's 1 kHz with the logger's
jittered stamps). The torques are the measured link-side joint torques (gravity included).

This script does not carry the data (GPL): clone the repository, then run::

    git clone https://github.com/marcocognetti/FrankaEmikaPandaDynModel
    python examples/real_data/convert_gaz_panda.py FrankaEmikaPandaDynModel real/panda/

It writes ``real/panda/excitation.npz`` (nldob's named NPZ schema: ``t`` from 0 s, ``position``, ``velocity`` and
``effort`` of ``panda_joint1`` to ``panda_joint7``, the logged velocities kept, the rows as logged: repeated
states and jittered stamps included) and the repository's LICENSE beside it.
``nldob validate real --data real/`` runs the study on it (and on ``real/lwr4`` if there).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import nldob

#: Where the recording lies in the repository.
LOG_DIR = "matlab/data/Exciting_Traj/Trajectory_1/rbt_log"
#: The recorded quantities: nldob's field, the file's stem.
FIELDS = (("position", "positions"), ("velocity", "velocity"), ("effort", "torques"))
#: The Panda's arm joints, in the order of the values of a sample (example-robot-data's names).
JOINTS = tuple(f"panda_joint{j}" for j in range(1, 8))
#: The log written, and the licence copied beside it.
LOG_NAME, LICENSE = "excitation.npz", "LICENSE"


def read_column(clone: Path, stem: str) -> np.ndarray:
    """The numbers of ``exciting_traj_<stem>.txt`` in the clone, refusing a missing file or a Git LFS pointer."""
    path = clone / LOG_DIR / f"exciting_traj_{stem}.txt"
    if not path.is_file():
        raise SystemExit(f"{path}: no such file (a clone of FrankaEmikaPandaDynModel is needed)")
    text = path.read_text()
    if text.startswith("version https://git-lfs"):
        raise SystemExit(f"{path} is a Git LFS pointer, not the data (run git lfs pull)")
    try:
        return np.loadtxt(path, ndmin=1)
    except ValueError as error:
        raise SystemExit(f"{path}: not one number a line ({error})") from error


def to_log(clone: Path) -> nldob.JointLog:
    """The recording as a :class:`nldob.JointLog` (each file's values reshaped to one row of seven a sample)."""
    times = read_column(clone, "time")
    arrays = {}
    for field, stem in FIELDS:
        values = read_column(clone, stem)
        if values.size != len(JOINTS) * times.size:
            raise SystemExit(
                f"exciting_traj_{stem}.txt has {values.size} values, not {len(JOINTS)} for each of the "
                f"{times.size} stamps of exciting_traj_time.txt"
            )
        arrays[field] = values.reshape(times.size, len(JOINTS))
    return nldob.JointLog(t=times - times[0], joint_names=JOINTS, source=f"Gaz et al. 2019 {LOG_DIR}", **arrays)


def convert(clone: Path, out_dir: Path) -> list[Path]:
    """Write :data:`LOG_NAME` and the licence into ``out_dir``; returns what was written."""
    log = to_log(clone)
    licence = clone / LICENSE
    if not licence.is_file():
        raise SystemExit(f"{licence}: no such file (the data are GPL-3.0: keep the licence with them)")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / LICENSE).write_bytes(licence.read_bytes())
    return [nldob.write_log(out_dir / LOG_NAME, log), out_dir / LICENSE]


def main(argv: list[str] | None = None) -> int:
    """Convert; print the paths written."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clone", type=Path, help="a clone of https://github.com/marcocognetti/FrankaEmikaPandaDynModel")
    parser.add_argument("out_dir", type=Path, help="where the log and the licence are written")
    print(*convert(**vars(parser.parse_args(argv))), sep="\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
