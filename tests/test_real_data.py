"""The real-data study: the converters of examples/real_data and ``nldob validate real`` (its pushes, its report).

The recordings themselves are not in the repository (docs/validation.md, "Real recordings"); these tests run the
same code on repositories laid out like FloBaRoID's and Gaz et al.'s, on a UR5 moving along known sines, and on
a Panda log made by inverse dynamics along known sines.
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
        log = nldob.read_log(tmp_path / "out" / f"run_{k}.npz", clock="logged")  # the stamps as converted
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
    from nldob.apps.validation import real_data as study

    ur5 = nldob.load_robot("ur5")
    dt = 5e-3  # the recordings' 200 Hz
    t = np.arange(0.0, 6.0, dt)  # two pushes 1 s apart or more (real_data.pushes) fit from 2 s to t_end - 1.5 s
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


def _gaz_clone(folder: Path, rows: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A folder laid out like FrankaEmikaPandaDynModel: the four files of one number a line, and the LICENSE."""
    logs = folder / "matlab" / "data" / "Exciting_Traj" / "Trajectory_1" / "rbt_log"
    logs.mkdir(parents=True)
    arrays = {
        "time": 3.0 + np.cumsum(rng.uniform(0.0007, 0.0016, rows)),
        **{stem: rng.normal(size=(rows, 7)) for stem in ("positions", "velocity", "torques")},
    }
    for stem, values in arrays.items():
        np.savetxt(logs / f"exciting_traj_{stem}.txt", values.reshape(-1))  # sample after sample, 7 values each
    (folder / "LICENSE").write_text("GNU GENERAL PUBLIC LICENSE\n")
    return arrays


def test_panda_converter_writes_the_samples_in_the_files_order(tmp_path):
    """The four files become one named log: t from 0, row k holding values 7k to 7k + 6 of each file, licence kept.

    Reference: the arrays written (row-major, as the recording stores a sample's seven values one after the
    other), read back with nldob.read_log against the converter's joint names.
    """
    arrays = _gaz_clone(tmp_path / "clone", 40, np.random.default_rng(2))
    convert = _module("convert_gaz_panda")
    written = convert.convert(tmp_path / "clone", tmp_path / "out")
    assert [path.name for path in written] == ["excitation.npz", "LICENSE"]
    log = nldob.read_log(tmp_path / "out" / "excitation.npz")
    assert log.joint_names == tuple(f"panda_joint{j}" for j in range(1, 8))
    np.testing.assert_allclose(log.t, arrays["time"] - arrays["time"][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.position, arrays["positions"], rtol=1e-15)
    np.testing.assert_allclose(log.velocity, arrays["velocity"], rtol=1e-15)
    np.testing.assert_allclose(log.effort, arrays["torques"], rtol=1e-15)
    assert (tmp_path / "out" / "LICENSE").read_text().startswith("GNU GENERAL PUBLIC LICENSE")


def test_panda_converter_refusals_are_one_line(tmp_path):
    """A missing file, a Git LFS pointer, a count of values that is not 7 per stamp, or no licence: one line each."""
    convert = _module("convert_gaz_panda")
    with pytest.raises(SystemExit, match=r"exciting_traj_time\.txt: no such file"):
        convert.convert(tmp_path / "nothing", tmp_path / "out")
    _gaz_clone(tmp_path / "clone", 20, np.random.default_rng(3))
    logs = tmp_path / "clone" / convert.LOG_DIR
    torques = (logs / "exciting_traj_torques.txt").read_text()
    (logs / "exciting_traj_torques.txt").write_text("version https://git-lfs.github.com/spec/v1\noid sha256:0\n")
    with pytest.raises(SystemExit, match=r"exciting_traj_torques\.txt is a Git LFS pointer"):
        convert.convert(tmp_path / "clone", tmp_path / "out")
    (logs / "exciting_traj_torques.txt").write_text("\n".join(torques.splitlines()[:-3]))
    with pytest.raises(SystemExit, match=r"exciting_traj_torques\.txt has 137 values, not 7 for each of the 20"):
        convert.convert(tmp_path / "clone", tmp_path / "out")
    (logs / "exciting_traj_torques.txt").write_text(torques)
    (tmp_path / "clone" / "LICENSE").unlink()
    with pytest.raises(SystemExit, match="LICENSE: no such file"):
        convert.convert(tmp_path / "clone", tmp_path / "out")
    assert not (tmp_path / "out" / "excitation.npz").exists()


def test_pushes_are_spaced_and_refused_on_a_short_log():
    """Pushes start at least two push durations apart (fewer than asked on a short log); a log too short is refused.

    From 2 s to t_end - 1.5 s with 1 s spacing: a 7 s log holds 4 pushes, whatever the count asked above that.
    """
    from nldob.apps.validation import real_data as study
    from nldob.exceptions import InvalidParameterError

    def log_of(duration: float) -> nldob.JointLog:
        t = np.arange(0.0, duration, 1e-3)
        zeros = np.zeros((len(t), 2))
        return nldob.JointLog(t, zeros, zeros, zeros, ("a", "b"), source="short")

    plan = study.pushes(log_of(7.0), 8, 20.0, seed=1)
    starts = np.array([start for start, _ in plan])
    assert len(plan) == 4 and np.all(np.diff(starts) >= 2 * study.PUSH_DURATION - 1e-12)
    assert all(np.linalg.norm(force) == pytest.approx(20.0) for _, force in plan)
    assert len(study.pushes(log_of(30.0), 8, 20.0, seed=1)) == 8
    with pytest.raises(InvalidParameterError, match="short lasts 3 s: too short for a push"):
        study.pushes(log_of(3.0), 8, 20.0, seed=1)


def test_validate_real_refuses_a_directory_without_datasets(tmp_path, capsys):
    """`nldob validate real` on a directory with neither lwr4/ nor panda/ fails in one line naming the converters."""
    from nldob.apps.cli import main

    assert main(["validate", "real", "--data", str(tmp_path), "--out-dir", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "holds none of lwr4/, panda/" in error[0] and "convert_gaz_panda.py" in error[0]
    assert not (tmp_path / "out").exists()


def _panda_log(arm: nldob.RobotModel, folder: Path) -> None:
    """``folder/panda/excitation.npz``: ``arm``'s inverse dynamics along known sines at 1 kHz plus seeded noise."""
    t = np.arange(0.0, 15.0, 1e-3)
    w = 2 * math.pi * 0.3
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    phase = np.arange(7) * 0.7
    q = q0 + 0.3 * np.sin(w * t[:, None] + phase)
    v = 0.3 * w * np.cos(w * t[:, None] + phase)
    a = -0.3 * w**2 * np.sin(w * t[:, None] + phase)
    tau = np.array([arm.inverse_dynamics(*row) for row in zip(q, v, a)])
    tau += np.random.default_rng(5).normal(scale=0.05, size=tau.shape)
    (folder / "panda").mkdir(parents=True)
    nldob.write_log(folder / "panda" / "excitation.npz", nldob.JointLog(t, q, v, tau, arm.dof_names))


@pytest.mark.slow
def test_validate_real_on_an_exact_panda_log(tmp_path, capsys):
    """On a Panda log that is the model's own inverse dynamics plus white noise, the nominal error is the noise's.

    The log is the reduced Panda's torque (Pinocchio RNEA) along known joint sines at 1 kHz plus seeded white
    torque noise of sigma = 0.05 N m (the detector's calibration needs excursions to fit a false-alarm rate).
    The nominal model's observer error after the start-up is below 2 sigma (the NDOB passes at most all of the
    noise, plus the discretization of 0.3 Hz motion at 1 kHz), and the 20 N flange pushes (torques of a few
    N m against thresholds of a few sigma) are each detected: two of the three asked, as two fit 1 s apart in
    the 5 s held out, which the Markdown says.
    """
    import json

    from nldob.apps.cli import main

    _panda_log(nldob.load_robot("panda"), tmp_path / "data")
    out = tmp_path / "out"
    arguments = ["validate", "real", "--data", str(tmp_path / "data"), "--out-dir", str(out), "--pushes", "3"]
    assert main(arguments) == 0
    assert "real-data report written to" in capsys.readouterr().out
    result = json.loads((out / "real_data.json").read_text())["panda"]
    nominal = next(iter(next(iter(result["errors"].values())).values()))
    assert len(nominal) == 7 and max(nominal) < 0.1
    pushes = result["contacts"]["pushes"]
    assert len(pushes) == 2 and all(push["detected"] for push in pushes)
    text = (out / "real_data.md").read_text()
    assert "## Franka Panda" in text and "2 of 2 pushes of 20 N detected (3 asked, 2 fit 1 s apart)" in text


def test_prediction_error_counts_friction_once():
    """On a log that is inverse dynamics plus a friction model, that model predicts it; the robot's own is not added.

    The UR5 carries URDF-like friction (set_friction) that the log does not have: given the log's friction model,
    the prediction error is the filters' only (< 0.1 N m: measured 0.03 N m, the 0.6 N m Coulomb step at each
    velocity reversal smeared by the 10 Hz low-pass, against torques of tens of N m; counting the robot's friction
    too would add its 1 N m). With the robot's friction instead, the error is the RMS of the difference of the two
    friction laws on the raw log, within the same 0.1 N m.
    """
    from nldob.apps.validation import real_data as study
    from nldob.friction import FrictionModel

    ur5 = nldob.load_robot("ur5")
    names = tuple(ur5.dof_names)
    friction = FrictionModel(
        names,
        np.full(6, 0.4),
        np.full(6, 0.3),
        np.linspace(-0.2, 0.2, 6),
        np.full(6, np.nan),
        np.full(6, np.nan),
        (0,) * 6,
    )
    t = np.arange(0.0, 8.0, 1e-3)
    w, phase = 2 * math.pi * 0.5, np.arange(6)
    q = np.array([0.0, -1.2, 1.4, -1.8, -1.571, 0.0]) + 0.4 * np.sin(w * t[:, None] + phase)
    v = 0.4 * w * np.cos(w * t[:, None] + phase)
    a = -0.4 * w**2 * np.sin(w * t[:, None] + phase)
    rigid = np.array([pin.rnea(ur5.model, ur5.data, ur5.configuration(x), y, z) for x, y, z in zip(q, v, a)])
    tau = rigid + 0.4 * v + 0.3 * np.sign(v) + friction.offset
    ur5.set_friction(viscous=0.0, coulomb=1.0)
    log = nldob.JointLog(t, q, v, tau, names)
    assert np.max(study.prediction_error(ur5, log, friction)) < 0.1
    difference = 1.0 * np.sign(v) - (0.4 * v + 0.3 * np.sign(v) + friction.offset)
    expected = np.sqrt(np.mean(difference**2, axis=0))
    np.testing.assert_allclose(study.prediction_error(ur5, log, None), expected, rtol=0, atol=0.1)


@pytest.mark.slow
def test_validate_real_takes_the_robot_variant_and_the_data_tell_a_bare_arm(tmp_path, capsys):
    """On a bare-arm log, ``--remove-subtree panda_hand`` predicts it to the noise; the model with its hand does not.

    The log is the Panda without its hand (inverse dynamics plus 0.05 N m white noise). Its nominal prediction
    error (the identification's criterion) is below 0.1 N m with ``--remove-subtree panda_hand`` (the noise,
    low-passed at 10 Hz, and the filters) and above 0.3 N m on some joint with the hand kept (its 0.73 kg on
    link 7, about 0.1 m from the wrist axes, weighs about 0.7 N m there). The report says the options it was
    run with, the variant's note, and each push's candidates, point status and flange force (full and force).
    Before, the study took no robot variant option.
    """
    import json

    from nldob.apps.cli import main

    _panda_log(nldob.load_robot("panda", remove_subtrees=["panda_hand"]), tmp_path / "data")
    errors = {}
    for label, variant in (("bare", ["--remove-subtree", "panda_hand"]), ("hand", [])):
        out = tmp_path / label
        arguments = ["validate", "real", "--data", str(tmp_path / "data"), "--dataset", "panda", *variant]
        assert main([*arguments, "--out-dir", str(out), "--pushes", "3", "--quiet"]) == 0
        result = json.loads((out / "real_data.json").read_text())["panda"]
        errors[label] = np.array(next(iter(next(iter(result["prediction"].values())).values())))
        text = (out / "real_data.md").read_text()
        assert ("--dataset panda --remove-subtree panda_hand --bandwidth" in text) == (label == "bare")
        assert ("Note: removed panda_hand and everything below" in text) == (label == "bare")
    capsys.readouterr()
    assert errors["bare"].max() < 0.1 and errors["hand"].max() > 0.3
    pushes = result["contacts"]["pushes"]
    assert pushes and all(
        {"flange_error_full_n", "flange_error_force_n", "observable_force_axes", "sigma_min_force"} <= set(push)
        for push in pushes
    )
    for push in (push for push in pushes if push["detected"]):
        assert push["link"] == push["candidates"][0] and push["point_status"] in ("fixed", "open", "none")
    assert main(["validate", "real", "--data", str(tmp_path / "data"), "--dataset", "lwr4"]) == 2
    assert "has no lwr4/" in capsys.readouterr().err


def test_published_models_load_without_friction_tags_and_report_the_repair(tmp_path):
    """A URDF with a negative friction tag loads once the tags are removed (damping kept); a repair is tabled.

    The UR5's URDF with a friction of -0.4 on its elbow is refused naming the joint; its copy without friction
    tags loads, with the damping of 0.3 kept as viscous friction and no Coulomb friction. With one body's
    moments breaking the triangle inequality (ixx > iyy + izz), --repair-inertia's table lists that link alone,
    its mass kept, its repaired principal moments satisfying the inequality.
    """
    import re

    from nldob.apps.validation import real_data as study
    from nldob.exceptions import RobotFileError
    from nldob.robots import robot_path

    text = robot_path("ur5")[0].read_text()
    elbow = text.index('<joint name="elbow_joint"')
    tagged = text[:elbow] + re.sub(
        r'<dynamics damping="0.0" friction="0.0"/>', '<dynamics damping="0.3" friction="-0.4"/>', text[elbow:], count=1
    )
    (tmp_path / "tagged.urdf").write_text(tagged)
    with pytest.raises(RobotFileError, match="elbow_joint"):
        nldob.load_robot(tmp_path / "tagged.urdf")
    copy = study.without_friction_tags(tmp_path / "tagged.urdf", tmp_path)
    robot = nldob.load_robot(copy)
    k = robot.dof_names.index("elbow_joint")
    assert robot.viscous[k] == 0.3 and not robot.coulomb.any()
    assert study.inertia_changes(copy, robot) == []
    forearm = text.index('<link name="forearm_link"')
    bad = text[:forearm] + re.sub(r'ixx="[^"]*"', 'ixx="0.2"', text[forearm:], count=1)
    (tmp_path / "bad.urdf").write_text(bad)
    repaired = nldob.load_robot(tmp_path / "bad.urdf", repair_inertia=True)
    (row,) = study.inertia_changes(tmp_path / "bad.urdf", repaired)
    assert row["link"] == "forearm_link" and row["mass_kg"][0] == pytest.approx(row["mass_kg"][1], rel=1e-3)
    small, middle, large = row["moments_after"]
    assert small + middle >= large * (1 - 1e-9) and max(row["moments_before"]) == pytest.approx(0.2, rel=0.1)
