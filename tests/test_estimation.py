"""Tests of nldob.estimation: the log -> observer -> estimate pipeline."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _logs import UR5_COULOMB, UR5_OFFSET, UR5_VISCOUS, pushed_ur5, ur5_with_friction
from _robots import robot

import nldob
from nldob.estimation import estimate_log
from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning
from nldob.friction import FrictionModel

GAIN = 300.0  # about nldob.gain_for_bandwidth(ur5, 10 Hz).gain = 295: >= 10 Hz in every direction


def _log(trajectory, effort=None, rows=slice(None)):
    effort = trajectory.tau if effort is None else effort
    return nldob.JointLog(
        trajectory.t[rows], trajectory.q[rows], trajectory.v[rows], effort[rows], robot("ur5").dof_names, "ur5.csv"
    )


def _rms(error):
    return float(np.sqrt(np.mean(error**2)))


def test_regular_log_matches_the_observer_and_the_truth():
    """On a regular log the pipeline gives the core observer's batch estimate, which tracks the known torque."""
    trajectory = pushed_ur5()
    result = estimate_log(_log(trajectory), robot("ur5"), GAIN)
    reference = nldob.NonlinearDisturbanceObserver(robot("ur5"), gain=GAIN, dt=1e-3).estimate(
        trajectory.q, trajectory.v, trajectory.tau
    )
    np.testing.assert_allclose(result.external_effort, reference, rtol=1e-9, atol=1e-9)  # same steps, same floats
    settled = trajectory.t > 0.2
    # >= 10 Hz first-order tracking of a 0.5 Hz raised cosine of <= 4 N m: lag error <= 4 pi 0.5 / (2 pi 10) = 0.1 N m
    assert np.abs(result.external_effort[settled] - trajectory.d[settled]).max() < 0.1
    assert result.joint_names == robot("ur5").dof_names and result.wrench is None


def test_irregular_sampling_uses_the_real_steps():
    """With steps of 1, 2 and 3 ms in turn (samples dropped) the estimate still tracks the known torque."""
    trajectory = pushed_ur5()
    keep = np.cumsum(np.r_[0, np.resize([1, 2, 3], 499)])
    keep = keep[keep < len(trajectory.t)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", LogWarning)  # 3 ms steps are not gaps
        result = estimate_log(_log(trajectory, rows=keep), robot("ur5"), GAIN)
    settled = trajectory.t[keep] > 0.2
    error = result.external_effort[settled] - trajectory.d[keep][settled]
    # the same 0.1 N m lag bound: the held torque is still exact over each longer step
    assert np.abs(error).max() < 0.1
    # the nominal step instead of the real ones would be wrong by a lot: check the test can fail
    wrong = nldob.NonlinearDisturbanceObserver(
        robot("ur5"), gain=GAIN, dt=float(np.median(np.diff(trajectory.t[keep])))
    )
    wrong_estimate = wrong.estimate(trajectory.q[keep], trajectory.v[keep], trajectory.tau[keep])
    assert np.abs(wrong_estimate[settled] - trajectory.d[keep][settled]).max() > 0.5  # 5 times the bound


def test_gap_warns():
    """A 50 ms hole in a 1 kHz log is reported as a gap, with its time."""
    trajectory = pushed_ur5()
    keep = np.r_[0:400, 450 : len(trajectory.t)]
    with pytest.warns(LogWarning, match=r"1 gap\(s\) in time, the first of 0.051 s after t = 0.399"):
        estimate_log(_log(trajectory, rows=keep), robot("ur5"), GAIN)


def test_friction_model_removes_friction_and_offset():
    """On a contact-free log with friction, the true friction model brings the estimate to ~0; none leaves f_c."""
    trajectory, effort = ur5_with_friction()
    ur5 = nldob.load_robot("ur5")
    model = FrictionModel(
        ur5.dof_names, UR5_VISCOUS, UR5_COULOMB, UR5_OFFSET, np.full(6, np.nan), np.full(6, np.nan), (0,) * 6, "ur5"
    )
    settled = trajectory.t > 0.3
    with_model = estimate_log(_log(trajectory, effort), ur5, GAIN, friction=model)
    without = estimate_log(_log(trajectory, effort), ur5, GAIN)
    # the Coulomb step at each reversal passes the observer as a 10 Hz low-passed transient: the RMS stays small
    assert _rms(with_model.external_effort[settled]) < 0.05
    assert _rms(without.external_effort[settled]) > 0.5  # of the order of f_c + b |v|
    np.testing.assert_array_equal(ur5.viscous, np.zeros(6))  # the robot's own friction is restored
    np.testing.assert_array_equal(ur5.coulomb, np.zeros(6))


def test_friction_from_yaml_path(tmp_path):
    """A friction YAML path is accepted in place of a model."""
    trajectory, effort = ur5_with_friction()
    path = tmp_path / "f.yaml"
    lines = ["joints:"] + [
        f"  {name}: {{viscous: {b}, coulomb: {c}, offset: {o}}}"
        for name, b, c, o in zip(robot("ur5").dof_names, UR5_VISCOUS, UR5_COULOMB, UR5_OFFSET, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    result = estimate_log(_log(trajectory, effort), robot("ur5"), GAIN, friction=path)
    assert _rms(result.external_effort[trajectory.t > 0.3]) < 0.05  # as above


def test_frame_momentum_and_progress():
    """--frame adds an (N, 6) wrench, the momentum observer runs, and progress ends at (N, N)."""
    trajectory = pushed_ur5()
    calls = []
    result = estimate_log(
        _log(trajectory, rows=slice(0, 300)), robot("ur5"), 60.0, observer="momentum", frame="tool0",
        progress=lambda done, total: calls.append((done, total)),
    )  # fmt: skip
    assert result.wrench is not None and result.wrench.shape == (300, 6) and result.frame == "tool0"
    assert calls[-1] == (300, 300) and len(calls) <= 201
    assert any("MomentumObserver" in note for note in result.notes)


def test_bad_arguments():
    """Unknown observers and frames are refused before the run."""
    log = _log(pushed_ur5(), rows=slice(0, 10))
    with pytest.raises(InvalidParameterError, match="observer 'luenberger'"):
        estimate_log(log, robot("ur5"), GAIN, observer="luenberger")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="no frame 'hand'"):
        estimate_log(log, robot("ur5"), GAIN, frame="hand")


def _still_ur5_log(bias, push, push_from):
    """A UR5 held still for 2 s: the logged torque is G(q) + bias, minus the push from ``push_from`` on.

    Held still (q'' = 0, v = 0) the manipulator equation leaves tau = G(q) - d, so the estimate is
    d - bias: the bias is what a tare measures while nothing touches the robot.
    """
    ur5 = robot("ur5")
    t = np.arange(2000, dtype=np.float64) / 1000.0
    q = np.tile(np.array([0.1, -1.2, 1.4, -1.6, -1.5, 0.3]), (len(t), 1))
    effort = np.tile(ur5.gravity(q[0]) + bias, (len(t), 1))
    effort[t >= push_from] -= push
    return nldob.JointLog(t, q, np.zeros_like(q), effort, ur5.dof_names, "still.csv")


def test_tare_removes_the_bias_measured_while_still():
    """tare="auto" subtracts the still robot's mean estimate (the -bias); T0:T1 tares before a later push.

    Tolerances: the observer (>= 10 Hz in every direction) starts from zero, and auto skips five time
    constants of its slowest direction, leaving exp(-5) = 0.7 % of the bias in the average; a 1 % margin
    of |bias| = 0.5 N m is 5 mN m.
    """
    bias = np.array([0.2, -0.5, 0.3, 0.1, -0.05, 0.02])
    push = np.array([0.0, 1.0, -0.8, 0.2, 0.0, 0.0])
    untared = estimate_log(_still_ur5_log(bias, push, 9.0), robot("ur5"), GAIN)
    np.testing.assert_allclose(untared.external_effort[-1], -bias, atol=1e-6)  # the bias shows as a force
    tared = estimate_log(_still_ur5_log(bias, push, 9.0), robot("ur5"), GAIN, tare="auto")
    assert np.abs(tared.external_effort[-500:]).max() < 5e-3
    assert tared.notes[-1].startswith("tare over t = ") and "found still" in tared.notes[-1]
    pushed = estimate_log(_still_ur5_log(bias, push, 1.0), robot("ur5"), GAIN, tare=(0.3, 0.9))
    np.testing.assert_allclose(pushed.external_effort[-1], push, atol=5e-3)  # the push, without the bias
    assert "given" in pushed.notes[-1]


def test_tare_errors_name_the_problem():
    """An interval outside the log, or a log that is never still, raises the library's error."""
    log = _still_ur5_log(np.zeros(6), np.zeros(6), 9.0)
    with pytest.raises(LogFormatError, match="holds no sample"):
        estimate_log(log, robot("ur5"), GAIN, tare=(5.0, 6.0))
    moving = nldob.JointLog(log.t, log.position, np.full_like(log.velocity, 0.5), log.effort, log.joint_names, "m.csv")
    with pytest.raises(LogFormatError, match="no still interval"):
        estimate_log(moving, robot("ur5"), GAIN, tare="auto")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow warnings inside the dynamics
@pytest.mark.parametrize("observer", ["ndob", "momentum"])
def test_an_overflowing_sample_is_an_error_naming_it(observer):
    """A velocity of 1e300 in a log gives NonFiniteError naming the log, the sample and its time, never NaN rows."""
    trajectory = pushed_ur5()
    velocity = trajectory.v.copy()
    velocity[150, 3] = 1e300
    log = nldob.JointLog(
        trajectory.t[:300], trajectory.q[:300], velocity[:300], trajectory.tau[:300], robot("ur5").dof_names, "ur5.csv"
    )
    with pytest.raises(nldob.NonFiniteError, match=r"ur5\.csv: sample 150 \(t = 0\.15 s\).*v\[3\] = 1e\+300"):
        estimate_log(log, robot("ur5"), GAIN, observer)
