"""The real-data study's tools (examples/real_data): the FloBaRoID converter and the semi-synthetic flange pushes.

The recordings themselves are not in the repository (docs/validation.md, "Real recordings"); these tests run the
same code on a repository laid out like FloBaRoID's and on a UR5 moving along known sines.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin
import pytest

import nldob

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "real_data"


def _module(name: str) -> ModuleType:
    """Import ``examples/real_data/<name>.py`` as a module."""
    spec = importlib.util.spec_from_file_location(f"real_data_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _recording(rng: np.random.Generator, rows: int) -> dict[str, np.ndarray]:
    """Arrays with FloBaRoID's keys and shapes: unix ``times`` at about 200 Hz, seven joint columns."""
    times = 1.46e9 + np.cumsum(rng.uniform(0.0045, 0.0055, rows))
    columns = {key: rng.normal(size=(rows, 7)) for key in ("positions", "velocities", "torques", "accelerations")}
    return {"times": times, **columns, "target_positions": np.zeros((rows, 7))}


@pytest.fixture
def flobaroid(tmp_path: Path) -> tuple[Path, list[dict[str, np.ndarray]]]:
    """A git repository with FloBaRoID's paths: three recordings, three URDFs and the licence, committed."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    repo = tmp_path / "FloBaRoID"
    (repo / "data" / "KUKA" / "HW").mkdir(parents=True)
    (repo / "model").mkdir()
    rng = np.random.default_rng(7)
    recordings = [_recording(rng, 50 + 10 * k) for k in range(3)]
    for k, arrays in enumerate(recordings, 1):
        np.savez(repo / "data" / "KUKA" / "HW" / f"measurements_{k}.npz", **arrays)  # type: ignore[arg-type]
    for name in ("kuka_lwr4.urdf", "kuka_lwr4_gaz.urdf", "kuka_lwr4_identified.urdf"):
        (repo / "model" / name).write_text(f"<robot name='{name}'/>\n")
    (repo / "LICENSE.md").write_text("GNU LESSER GENERAL PUBLIC LICENSE\n")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "data"], check=True)
    return repo, recordings


def test_converter_writes_named_logs_with_the_recorded_columns(flobaroid, tmp_path):
    """Each run becomes a named NPZ log: t from 0 (the unix stamps' differences), columns by joint, velocities kept.

    Reference: the arrays written into the repository, read back with nldob.read_log (no robot: the log's own order).
    """
    repo, recordings = flobaroid
    convert = _module("convert_flobaroid")
    written = convert.convert(repo, tmp_path / "out", data_revision="HEAD")
    assert {path.name for path in written} >= {"run_1.npz", "run_2.npz", "run_3.npz", "LICENSE.md"}
    for k, arrays in enumerate(recordings, 1):
        log = nldob.read_log(tmp_path / "out" / f"run_{k}.npz")
        assert log.joint_names == convert.JOINTS
        np.testing.assert_allclose(log.t, arrays["times"] - arrays["times"][0], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(log.position, arrays["positions"])
        np.testing.assert_array_equal(log.velocity, arrays["velocities"])
        np.testing.assert_array_equal(log.effort, arrays["torques"])
    assert (tmp_path / "out" / "kuka_lwr4_gaz.urdf").read_text() == "<robot name='kuka_lwr4_gaz.urdf'/>\n"


def test_converter_refuses_lfs_pointers_and_missing_history(flobaroid, tmp_path):
    """A Git LFS pointer in place of a recording, or a revision the clone lacks, is refused in one line naming it."""
    repo, _ = flobaroid
    convert = _module("convert_flobaroid")
    with pytest.raises(SystemExit, match=r"cannot read data/KUKA/HW/measurements_1\.npz at 4e2e5a2"):
        convert.convert(repo, tmp_path / "out")  # the real commit is not in this repository
    pointer = "version https://git-lfs.github.com/spec/v1\noid sha256:0\nsize 1\n"
    (repo / "data" / "KUKA" / "HW" / "measurements_1.npz").write_text(pointer)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "commit", "-q", "-am", "lfs"], check=True)
    with pytest.raises(SystemExit, match=r"measurements_1\.npz at HEAD is a Git LFS pointer"):
        convert.convert(repo, tmp_path / "out", data_revision="HEAD")


@pytest.mark.slow
def test_flange_pushes_take_off_the_torque_that_does_the_force_s_work():
    r"""The torque the pushes take off does the force's power: :math:`(\tau - \tau')^\top\dot q = f^\top\dot p`.

    Independent reference: the flange's velocity :math:`\dot p` by central differences (step h = 1e-5 s on the
    analytic joint sines) of its position from Pinocchio's forward kinematics, not the Jacobian; the tolerance
    1e-7 relative covers the O(h²) difference error and rounding (about 1e-9 here). Outside the pushes the effort
    is untouched.
    """
    study = _module("study")
    ur5 = nldob.load_robot("ur5")
    dt = 5e-3  # the recordings' 200 Hz
    t = np.arange(0.0, 4.0, dt)
    phase = np.arange(6)
    q0 = np.array([0.0, -1.2, 1.4, -1.8, -1.571, 0.0])

    def angles(time: np.ndarray) -> np.ndarray:
        values: np.ndarray = q0 + 0.4 * np.sin(2 * math.pi * 0.5 * np.asarray(time)[..., None] + phase)
        return values

    position = angles(t)
    velocity = 0.4 * 2 * math.pi * 0.5 * np.cos(2 * math.pi * 0.5 * t[:, None] + phase)
    effort = np.random.default_rng(3).normal(size=position.shape)
    log = nldob.JointLog(t, position, velocity, effort, tuple(ur5.dof_names))
    plan = study.pushes(log, 2, 15.0, seed=4)
    pushed, forces = study.with_pushes(ur5, log, plan, frame="tool0")
    data, frame = ur5.model.createData(), ur5.model.getFrameId("tool0")

    def flange(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(ur5.model, data, ur5.configuration(q))
        translation: np.ndarray = np.array(data.oMf[frame].translation, dtype=float)  # a copy: oMf is overwritten
        return translation

    inside = np.flatnonzero(np.linalg.norm(forces, axis=1) > 1.0)[1:-1]
    assert len(inside) > 150 and np.all(np.abs(np.linalg.norm(forces, axis=1) - 15.0) <= 15.0)
    for k in inside[::10]:
        h = 1e-5
        rate = (flange(angles(t[k] + h)) - flange(angles(t[k] - h))) / (2 * h)
        power = (effort[k] - pushed.effort[k]) @ velocity[k]
        assert power == pytest.approx(forces[k] @ rate, rel=1e-7, abs=1e-9)
    untouched = np.linalg.norm(forces, axis=1) == 0
    np.testing.assert_array_equal(pushed.effort[untouched], effort[untouched])
    assert untouched.sum() > len(t) // 2
