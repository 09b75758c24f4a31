"""Tests of nldob.friction: friction identified from a simulated contact-free log, and its YAML file."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from _logs import UR5_COULOMB, UR5_OFFSET, UR5_VISCOUS, ur5_with_friction
from _robots import robot

import nldob
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning, NonFiniteError
from nldob.fit_samples import log_samples
from nldob.friction import identify_friction, load_friction, save_friction


def _log():
    trajectory, effort = ur5_with_friction()
    return nldob.JointLog(trajectory.t, trajectory.q, trajectory.v, effort, robot("ur5").dof_names, "ur5.csv")


def test_recovers_known_coefficients():
    """The fit recovers the simulated viscous, Coulomb and offset terms of every UR5 joint.

    Tolerances: the simulator's Coulomb law chatters on its 4-step RK4 grid at each velocity reversal, so
    the plant's friction there is not exactly b v + f_c sgn(v) on the samples; with 0.4 rad sines at
    0.5 Hz this leaves errors of at most 2.1 % (viscous), 1.3 % (Coulomb) and 6e-4 N m (offset) with
    the defaults; the bounds leave a factor of about 2.
    """
    fit = identify_friction(_log(), robot("ur5"))
    assert fit.joint_names == robot("ur5").dof_names
    np.testing.assert_allclose(fit.viscous, UR5_VISCOUS, rtol=0.05)
    np.testing.assert_allclose(fit.coulomb, UR5_COULOMB, rtol=0.03)
    np.testing.assert_allclose(fit.offset, UR5_OFFSET, atol=2e-3)
    assert (fit.r2 > 0.999).all() and (fit.rms < 0.02).all()  # residual RMS well below f_c
    # identify's samples: 4 s at 1 kHz kept every 25th (4 per 10 Hz period, 160), less 0.357 s at each end and
    # the slow samples
    assert min(fit.samples) > 100


def test_joint_that_does_not_move_is_left_out():
    """A joint without motion both ways is not fitted: a LogWarning names it and the model omits it."""
    log = _log()
    frozen = log.velocity.copy()
    frozen[:, 5] = 0.0
    still = nldob.JointLog(log.t, log.position, frozen, log.effort, log.joint_names, log.source)
    with pytest.warns(LogWarning, match="wrist_3_joint: not fitted"):
        fit = identify_friction(still, robot("ur5"))
    assert "wrist_3_joint" not in fit.joint_names and len(fit.joint_names) == 5
    assert fit.offsets(robot("ur5"))[5] == 0.0


def test_bad_inputs():
    """Logs not aligned to the robot, too short, or a cut-off above Nyquist are refused."""
    log = _log()
    with pytest.raises(LogFormatError, match="are not slider's"):
        identify_friction(log, robot("slider"))
    with pytest.raises(InvalidParameterError, match="Nyquist"):
        identify_friction(log, robot("ur5"), cutoff_hz=600.0)
    short = nldob.JointLog(log.t[:10], log.position[:10], log.velocity[:10], log.effort[:10], log.joint_names)
    with pytest.raises(LogFormatError, match="10 samples"):
        identify_friction(short, robot("ur5"))


def test_yaml_round_trip_and_apply(tmp_path):
    """save_friction then load_friction gives the same model, which sets the robot's friction and offsets."""
    fit = identify_friction(_log(), robot("ur5"))
    path = save_friction(tmp_path / "friction.yaml", fit)
    assert path.read_text().startswith("# nldob friction model")
    loaded = load_friction(path)
    assert loaded.joint_names == fit.joint_names and loaded.robot == "ur5"
    for key in ("viscous", "coulomb", "offset", "r2", "rms"):
        np.testing.assert_allclose(getattr(loaded, key), getattr(fit, key), rtol=1e-15)
    target = nldob.load_robot("ur5")
    loaded.apply(target)
    np.testing.assert_allclose(target.viscous, fit.viscous, rtol=1e-15)
    np.testing.assert_allclose(target.coulomb, fit.coulomb, rtol=1e-15)
    np.testing.assert_allclose(loaded.offsets(target), fit.offset, rtol=1e-15)
    with pytest.raises(LogFormatError, match="names joint 'shoulder_pan_joint', which slider does not have"):
        loaded.apply(robot("slider"))


def test_hand_written_yaml(tmp_path):
    """A minimal hand-written file (viscous and coulomb per joint) is accepted; offset defaults to 0."""
    path = tmp_path / "f.yaml"
    path.write_text("joints:\n  slider: {viscous: 1.2, coulomb: 0.3}\n")
    model = load_friction(path)
    assert model.joint_names == ("slider",) and model.offset[0] == 0.0 and np.isnan(model.r2[0])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("joints: [1, 2]", "expected a mapping 'joints:'"),
        ("joints:\n  a: {coulomb: 1}\n", "joints.a has no 'viscous'"),
        ("joints:\n  a: {viscous: -1, coulomb: 1}\n", "joints.a.viscous is -1; friction coefficients must be >= 0"),
        ("joints:\n  a: {viscous: fast, coulomb: 1}\n", "joints.a.viscous is 'fast', expected a finite number"),
        ("joints: {a: [1\n", "cannot read friction file"),
        ("joints:\n  a: {viscous: 1, coulomb: 1, samples: many}\n", "joints.a.samples is 'many', expected a count"),
        ("joints:\n  a: {viscous: 1, coulomb: 1, samples: -3}\n", "joints.a.samples is -3"),
        ("joints:\n  a: {viscous: 1, coulomb: 1, samples: 2.5}\n", "joints.a.samples is 2.5"),
        ("joints:\n  a: {viscous: .nan, coulomb: 1}\n", "joints.a.viscous is nan, expected a finite number"),
        ("joints:\n  a: {viscous: 1, coulomb: 1, offset: .inf}\n", "joints.a.offset is inf"),
    ],
)
def test_bad_yaml(tmp_path, text, expected):
    """Malformed friction files give a one-line LogFormatError naming the key."""
    path = tmp_path / "f.yaml"
    path.write_text(text)
    with pytest.raises(LogFormatError, match=expected) as info:
        load_friction(path)
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_dropouts_are_bridged_and_the_samples_are_identify_dynamics_own():
    """With 4-9 ms dropouts every 0.3 s the fit still recovers the friction, on identify_dynamics' samples.

    identify_friction and identify_dynamics share one rule (nldob.fit_samples.log_samples): the dropouts,
    shorter than 1/(4 f_c) = 25 ms, are bridged (a note says so) rather than filtered across as if the log
    were regular, and each joint's fitted samples are exactly log_samples' samples moving faster than
    min_speed (before, the whole log was filtered on its own irregular rows, every sample fitted and 3
    cut-off periods trimmed at each end). Tolerances as in test_recovers_known_coefficients.
    """
    full = _log()
    rng = np.random.default_rng(3)
    lost = np.zeros(len(full.t), dtype=bool)
    for start in np.arange(300, len(full.t) - 300, 300):
        lost[start : start + int(rng.integers(4, 10))] = True
    log = nldob.JointLog(
        full.t[~lost], full.position[~lost], full.velocity[~lost], full.effort[~lost], full.joint_names, "gaps.csv"
    )
    fit = identify_friction(log, robot("ur5"))
    np.testing.assert_allclose(fit.viscous, UR5_VISCOUS, rtol=0.05)
    np.testing.assert_allclose(fit.coulomb, UR5_COULOMB, rtol=0.03)
    np.testing.assert_allclose(fit.offset, UR5_OFFSET, atol=2e-3)
    assert any("bridged" in note for note in fit.notes)
    samples = log_samples(robot("ur5"), log, 10.0)
    moving = (np.abs(samples.v) >= 0.05).sum(axis=0)
    assert fit.samples == tuple(int(n) for n in moving)


def test_missing_file(tmp_path):
    """A missing friction file is a FileNotFoundError with the path."""
    with pytest.raises(FileNotFoundError, match="friction file not found"):
        load_friction(tmp_path / "none.yaml")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow warnings inside the filter and the fit
@pytest.mark.parametrize(("field", "value"), [("velocity", 1e300), ("effort", 1e305), ("velocity", -1e200)])
def test_a_fit_that_overflows_is_refused_and_nothing_written(tmp_path, field, value):
    """One absurd sample makes the fit overflow: NonFiniteError naming the log, never viscous: .nan in a file."""
    trajectory, effort = ur5_with_friction()
    arrays = {"velocity": trajectory.v.copy(), "effort": effort.copy()}
    arrays[field][2000, 1] = value
    log = nldob.JointLog(
        trajectory.t, trajectory.q, arrays["velocity"], arrays["effort"], robot("ur5").dof_names, "bad.csv"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with pytest.raises(NonFiniteError, match=r"bad\.csv") as caught:
            identify_friction(log, robot("ur5"))
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("key", ["viscous", "coulomb", "offset"])
def test_save_refuses_non_finite_coefficients(tmp_path, key):
    """A friction model with a NaN coefficient is not written (no file at all)."""
    model = load_friction(_written(tmp_path))
    getattr(model, key)[0] = np.nan
    with pytest.raises(NonFiniteError, match=rf"{key}\[0\] is nan"):
        save_friction(tmp_path / "out.yaml", model)
    assert not (tmp_path / "out.yaml").exists()


def _written(tmp_path):
    path = tmp_path / "f.yaml"
    path.write_text("joints:\n  a: {viscous: 1, coulomb: 0.5}\n  b: {viscous: 2, coulomb: 0.1, offset: 0.2}\n")
    return path


def _nested_aliases(levels, width=9):
    """A friction YAML whose viscous is ``width ** levels`` numbers through ``levels`` nested aliases."""
    lines = [f"a0: &a0 [{', '.join(['1'] * width)}]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, levels)]
    return "\n".join([*lines, f"joints:\n  a: {{viscous: *a{levels - 1}, coulomb: 1}}\n"])


def test_nested_aliases_are_refused_at_once(tmp_path):
    """A 1 KB file of 20 nested aliases (9^20 numbers expanded) is refused in one short line, in well under 10 s.

    It used to hang (over 2 minutes, then a 322 KB message at five levels): the check counts the values with
    every alias expanded, on the node graph where an alias is shared, before anything is built. Run in a
    subprocess with a timeout so that a hang fails the test instead of stalling the suite.
    """
    path = tmp_path / "bomb.yaml"
    path.write_text(_nested_aliases(20))
    assert path.stat().st_size < 1500
    code = (
        "import sys\nfrom nldob.friction import load_friction\n"
        f"try:\n    load_friction({str(path)!r})\nexcept Exception as error:\n"
        "    print(type(error).__name__, error)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(nldob.__file__).parents[1])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    out = done.stdout.strip()
    assert out.startswith("LogFormatError friction file bomb.yaml expands to more than 100000 values"), done
    assert "\n" not in out and len(out) < 200


def test_a_large_value_is_named_in_a_short_line(tmp_path):
    """A value of 12^4 numbers (within the bounds) is named by its first few items: one line under 200 characters."""
    path = tmp_path / "big.yaml"
    path.write_text(_nested_aliases(4, 12))
    with pytest.raises(LogFormatError, match=r"joints\.a\.viscous is \[\[\[\[1, 1, 1, 1, 1, 1, \.\.\.\]") as info:
        load_friction(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 200


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("joints: " + "[" * 50_000 + "]" * 50_000 + "\n", "nests deeper than 32 levels"),  # was a RecursionError
        ("x: &x [" * 40 + "1" + "]" * 40 + "\njoints: {a: {viscous: 1, coulomb: 1}}\n", "nests deeper than 32"),
        ("joints: &j {a: {viscous: 1, coulomb: 1, again: *j}}\n", "holds an alias inside its own anchor"),
        ("joints:\n  a: {viscous: 1, coulomb: [1,\n" + "x" * 5000 + ": ]: }\n", "at line 3, column 5001"),
    ],
)
def test_deep_recursive_or_long_yaml_is_one_short_line(tmp_path, text, expected):
    """Nesting past the bound, an alias inside itself, a syntax error on a 5000-character line: one short line."""
    path = tmp_path / "f.yaml"
    path.write_text(text)
    with pytest.raises(LogFormatError, match=expected) as info:
        load_friction(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 200


def test_a_file_larger_than_the_bound_is_refused_unread(tmp_path):
    """A friction file over 1 MiB (a log given by mistake) is refused naming its size and the bound."""
    path = tmp_path / "big.yaml"
    path.write_text("joints:\n  a: {viscous: 1, coulomb: 1}\n" + "#" * (1 << 20) + "\n")
    with pytest.raises(LogFormatError, match=r"is 1048615 bytes, more than a friction YAML needs \(at most 1048576\)"):
        load_friction(path)
