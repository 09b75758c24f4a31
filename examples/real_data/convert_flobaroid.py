"""Turn FloBaRoID's KUKA LWR4+ excitation recordings into nldob logs, from a clone of its repository.

FloBaRoID (https://github.com/kjyv/FloBaRoID, Stefan Bethge, IIT; GNU LGPL 3.0) recorded three
contact-free excitation runs of a real KUKA LWR4+ at 200 Hz with the joint torque sensors
(``data/KUKA/HW/measurements_{1,2,3}.npz``: ``times``, ``positions``, ``velocities``, ``torques``,
``accelerations`` and the targets; runs 1 and 2 repeat one trajectory, run 3 is another). Since 2026 the
files are Git LFS pointers; the commit that added them (``4e2e5a2``, 2016-04-11) holds the data itself,
and its ``model/kuka_lwr4.urdf`` is the nominal model the runs were identified from. The repository's
present ``model/kuka_lwr4_gaz.urdf`` (inertial parameters of Gaz et al. 2016) and
``model/kuka_lwr4_identified.urdf`` (FloBaRoID's identified model, with viscous and Coulomb friction)
are the published models the study compares with.

This script does not carry the data: clone the repository (full history), then run::

    git clone https://github.com/kjyv/FloBaRoID
    python examples/real_data/convert_flobaroid.py FloBaRoID real/lwr4/

It writes ``real/lwr4/run_{1,2,3}.npz`` (nldob's named NPZ schema: ``t`` from 0 s, ``position``,
``velocity`` and ``effort`` by joint name, the logged velocities kept), and the three URDFs, unchanged,
with FloBaRoID's LICENSE.md beside them. ``nldob validate real --data real/`` runs the study.
"""

from __future__ import annotations

import argparse
import io
import subprocess
from pathlib import Path

import numpy as np

import nldob

#: The commit that added the hardware recordings (before they became Git LFS pointers).
DATA_COMMIT = "4e2e5a2992f2175aa4e494c0d827590435a969a8"
#: The LWR's joints, in the order of the recordings' columns (that of the nominal URDF).
JOINTS = tuple(f"lwr_{j}_joint" for j in range(7))
#: What is taken from the clone: (revision, path in the repository, file written).
FILES = (
    *((DATA_COMMIT, f"data/KUKA/HW/measurements_{k}.npz", f"measurements_{k}.npz") for k in (1, 2, 3)),
    (DATA_COMMIT, "model/kuka_lwr4.urdf", "kuka_lwr4.urdf"),
    ("HEAD", "model/kuka_lwr4_gaz.urdf", "kuka_lwr4_gaz.urdf"),
    ("HEAD", "model/kuka_lwr4_identified.urdf", "kuka_lwr4_identified.urdf"),
    ("HEAD", "LICENSE.md", "LICENSE.md"),
)


def git_show(clone: Path, revision: str, path: str) -> bytes:
    """The bytes of ``path`` at ``revision`` in the git repository ``clone`` (a clone or a bare directory)."""
    result = subprocess.run(
        ["git", "--git-dir", str(_git_dir(clone)), "show", f"{revision}:{path}"], capture_output=True, check=False
    )
    if result.returncode != 0:
        message = result.stderr.decode(errors="replace").strip()
        raise SystemExit(f"{clone}: cannot read {path} at {revision[:7]}: {message} (a full clone is needed)")
    return result.stdout


def _git_dir(clone: Path) -> Path:
    """The git directory of ``clone``: its ``.git`` for a work tree, itself for a bare repository."""
    return clone / ".git" if (clone / ".git").exists() else clone


def to_log(recording: bytes, source: str) -> nldob.JointLog:
    """One FloBaRoID recording (the bytes of its ``.npz``) as a :class:`nldob.JointLog`, the logged velocities kept."""
    with np.load(io.BytesIO(recording)) as data:
        times = np.asarray(data["times"], dtype=float)
        if data["positions"].shape[1] != len(JOINTS):
            raise SystemExit(f"{source}: {data['positions'].shape[1]} joint columns, the LWR4+ has {len(JOINTS)}")
        return nldob.JointLog(
            t=times - times[0],
            position=np.asarray(data["positions"], dtype=float),
            velocity=np.asarray(data["velocities"], dtype=float),
            effort=np.asarray(data["torques"], dtype=float),
            joint_names=JOINTS,
            source=source,
        )


def convert(clone: Path, out_dir: Path, data_revision: str = DATA_COMMIT) -> list[Path]:
    """Write the logs ``run_{1,2,3}.npz`` and the URDFs and licence into ``out_dir``; returns what was written.

    ``data_revision`` replaces :data:`DATA_COMMIT` (for a repository laid out like FloBaRoID's, e.g. in tests).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for revision, path, name in FILES:
        revision = data_revision if revision == DATA_COMMIT else revision
        content = git_show(clone, revision, path)
        if content.startswith(b"version https://git-lfs"):
            raise SystemExit(f"{path} at {revision[:7]} is a Git LFS pointer, not the data")
        if name.startswith("measurements_"):
            run = name.removeprefix("measurements_").removesuffix(".npz")
            written.append(nldob.write_log(out_dir / f"run_{run}.npz", to_log(content, f"FloBaRoID {path}")))
        else:
            target = out_dir / name
            target.write_bytes(content)
            written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    """Convert; print what was written."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clone", type=Path, help="a full clone of https://github.com/kjyv/FloBaRoID")
    parser.add_argument("out_dir", type=Path, help="where the logs and URDFs are written")
    args = parser.parse_args(argv)
    for path in convert(args.clone, args.out_dir):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
