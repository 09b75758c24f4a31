"""Tests of nldob.timing: the torque that matches velocities derived from positions.

The property (docs/real-robots.md, "Derived velocities and the torque timing"): with no external
force, an observer fed velocities differenced from the positions returns a spurious estimate when it
pairs the velocity step with tau_{k-1}, and (almost) none with the matched torque. It is checked on
the slider and on a UR5 under random applied torques, with exact and with quantized positions,
through the observers' public ``estimate`` and through ``nldob estimate``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import nldob
from nldob.apps.cli import main
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError
from nldob.timing import VELOCITY_SCHEMES, TorqueMatcher, matched_torque

DT = 1e-3
DERIVED = ("backward_difference", "central_difference")
UR5_POSTURE = np.array([0.0, -1.2, 1.5, -1.0, -1.57, 0.0])


def _derived_velocity(Q: np.ndarray, scheme: str) -> np.ndarray:
    """Velocities from positions: backward differences (v_0 = 0, the log starts at rest) or numpy.gradient."""
    if scheme == "backward_difference":
        return np.vstack([np.zeros((1, Q.shape[1])), np.diff(Q, axis=0) / DT])
    return np.asarray(np.gradient(Q, DT, axis=0, edge_order=1))


@functools.cache
def _random_torque_run(name: str, duration: float = 1.0) -> tuple[nldob.RobotModel, nldob.Trajectory]:
    """The robot at rest, then a PD hold plus white random torques (no external force), simulated exactly.

    The estimate at the last sample uses numpy.gradient's one-sided velocity, which no torque matches
    (see matched_torque); the checks leave that sample out.

    The slider's friction is removed, so it is the double integrator m qdd = tau for which the pairing is
    exact; the UR5 keeps its URDF (no friction) and moves under gravity, Coriolis and a varying D(q).
    """
    robot = nldob.load_robot(name)
    rng = np.random.default_rng(13)
    sigma = 0.5 if name == "slider" else 3.0  # N or N m: increments comparable to the held torque
    q0 = robot.neutral() if name == "slider" else UR5_POSTURE
    n = round(duration / DT) + 1
    kicks = rng.normal(0.0, sigma, (n, robot.nv))
    kicks[0] = 0.0  # the log starts at rest, its first torque holding the robot still
    if name == "slider":
        robot.set_friction(viscous=0.0, coulomb=0.0)
    stiffness = np.diag(robot.inertia(q0)) * (2 * math.pi * 3.0) ** 2

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        k = round(t / DT)
        hold = robot.gravity(q) + stiffness * (q0 - q) - 2.0 * np.sqrt(stiffness * np.diag(robot.inertia(q0))) * v
        return np.asarray(hold + kicks[k])

    zero = np.zeros(robot.nv)
    return robot, nldob.simulate(robot, torque, lambda t: zero, q0, zero, duration, dt=DT, substeps=4)


def _observers(robot: nldob.RobotModel) -> list[nldob.Observer]:
    """Both observers at a 10 Hz bandwidth (NDOB: in its slowest direction), default discretizations."""
    return [
        nldob.NonlinearDisturbanceObserver(robot, gain=nldob.gain_for_bandwidth(robot, 10.0).gain, dt=DT),
        nldob.MomentumObserver(robot, gain=2 * math.pi * 10.0, dt=DT),
    ]


def _rms(x: np.ndarray) -> float:
    """RMS over every sample but the last (see _random_torque_run)."""
    return float(np.sqrt(np.mean(x[:-1] ** 2)))


def test_weights_and_ends():
    """The rows are the documented combinations, the end samples standing in for their missing neighbours."""
    tau = np.array([[1.0], [2.0], [4.0], [8.0], [16.0]])
    np.testing.assert_array_equal(matched_torque(tau, "sampled"), tau)
    np.testing.assert_array_equal(matched_torque(tau, "backward_difference")[:, 0], [1.0, 1.5, 3.0, 6.0, 12.0])
    central = matched_torque(tau, "central_difference")[:, 0]
    np.testing.assert_array_equal(central, [1.25, 2.25, 4.5, 9.0, 14.0])  # ends: tau_{-1} = tau_0, tau_N = tau_{N-1}
    assert matched_torque(np.empty((0, 3)), "central_difference").shape == (0, 3)


def test_streaming_equals_batch(rng):
    """TorqueMatcher.push gives the rows of matched_torque, with its lag (central: the last row is not known)."""
    tau = rng.normal(size=(50, 3))
    for scheme in VELOCITY_SCHEMES:
        matcher = TorqueMatcher(scheme)
        out = [matcher.push(row) for row in tau]
        assert all(row is None for row in out[: matcher.lag])
        streamed = np.array(out[matcher.lag :], dtype=np.float64)
        assert len(streamed) == len(tau) - matcher.lag
        np.testing.assert_allclose(streamed, matched_torque(tau, scheme)[: len(streamed)], rtol=0, atol=1e-15)
        matcher.reset()
        assert (matcher.push(tau[0]) is None) == (matcher.lag == 1)


def test_bad_inputs():
    """Unknown schemes, wrong shapes and non-finite torques raise the library's errors."""
    with pytest.raises(InvalidParameterError, match="velocity scheme 'forward'"):
        matched_torque(np.zeros((3, 1)), "forward")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError):
        TorqueMatcher("backward-difference")  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="expected"):
        matched_torque(np.zeros(3), "sampled")
    with pytest.raises(NonFiniteError, match=r"TAU\[1, 0\] is nan"):
        matched_torque(np.array([[0.0], [np.nan]]), "backward_difference")
    matcher = TorqueMatcher("backward_difference")
    matcher.push([1.0, 2.0])
    with pytest.raises(DimensionError):
        matcher.push([1.0, 2.0, 3.0])


@pytest.mark.parametrize("scheme", DERIVED)
def test_slider_double_integrator_is_exact(scheme):
    """Slider without friction: with the matched torque both observers return 0 to rounding, not with tau_{k-1}.

    Tolerance 1e-9 N: RK4 is exact for a held torque on a double integrator, so what remains is rounding
    of second differences of positions of ~0.05 m (~1e-17 m) divided by dt^2 and times m = 0.4 kg,
    ~1e-11 N, with a factor 100 of margin. With tau_{k-1} the error is the torque increments' half
    (kicks of 0.5 N), filtered: measured ~0.01 N RMS; the bound 1e-3 N is 1e6 times the other one.
    """
    robot, run = _random_torque_run("slider")
    V = _derived_velocity(run.q, scheme)
    for observer in _observers(robot):
        matched = observer.estimate(run.q, V, matched_torque(run.tau, scheme))
        naive = observer.estimate(run.q, V, run.tau)
        assert np.abs(matched[:-1]).max() < 1e-9, type(observer).__name__
        assert _rms(naive) > 1e-3, type(observer).__name__


@pytest.mark.parametrize("scheme", DERIVED)
def test_ur5_spurious_estimate_vanishes(scheme):
    """UR5 under random torques: the matched torque leaves < 1 % of the spurious estimate of tau_{k-1}.

    What the pairing cannot remove is the change of D(q), C and G within the two or three samples of
    the velocity window: relative to the torque increments it pairs, of order dt |dD/dt| / |D|, about
    1e-3 here (joint rates up to ~1 rad/s); measured 5e-5 to 5e-4. The bound 1e-2 leaves a factor of 10
    above that order of magnitude. The naive error is the half increments of 3 N m kicks, passed by
    the NDOB's fast directions (~1 N m RMS) and filtered at 10 Hz by the momentum observer (~0.1 N m).
    """
    robot, run = _random_torque_run("ur5")
    V = _derived_velocity(run.q, scheme)
    for observer in _observers(robot):
        matched = observer.estimate(run.q, V, matched_torque(run.tau, scheme))
        naive = observer.estimate(run.q, V, run.tau)
        assert _rms(naive) > 0.05, type(observer).__name__
        assert _rms(matched) < 1e-2 * _rms(naive), type(observer).__name__


@pytest.mark.parametrize(("name", "quantum"), [("slider", 1e-6), ("ur5", 2 * math.pi / 2**19)])
@pytest.mark.parametrize("scheme", DERIVED)
def test_quantized_positions(name, quantum, scheme):
    """Quantized positions: the matched torque leaves the quantization response alone; tau_{k-1} adds timing error.

    The quantization's response is the difference between the estimates from quantized and exact
    positions, both with the matched torque. With tau_{k-1}, what exceeds that response is the timing
    error of exact positions. For the slider the observers are linear in (v, tau), so both identities
    hold to rounding; for the UR5 the nonlinear terms see positions a quantum apart, so 5 % is allowed
    (slider: 1 um linear encoder; UR5: 2^19 counts/rev).
    """
    robot, run = _random_torque_run(name)
    Q = np.round(run.q / quantum) * quantum
    V, V_exact = _derived_velocity(Q, scheme), _derived_velocity(run.q, scheme)
    torque = matched_torque(run.tau, scheme)
    for observer in _observers(robot):
        label = type(observer).__name__
        matched = observer.estimate(Q, V, torque)
        quantization = matched - observer.estimate(run.q, V_exact, torque)
        naive = observer.estimate(Q, V, run.tau)
        timing = observer.estimate(run.q, V_exact, run.tau)
        assert _rms(matched) <= 1.05 * _rms(quantization) + 1e-9, label
        assert _rms(naive - quantization) == pytest.approx(_rms(timing), rel=0.05), label
        assert _rms(timing) > 0.05 * _rms(quantization), label  # the timing error is not lost in the noise


def test_command_line_log_without_velocities(tmp_path, capsys):
    """``nldob estimate`` on a CSV without velocity columns pairs the central differences with the matched torque.

    The reader differentiates positions with numpy.gradient and marks the log ``central_difference``, so the
    observer pairs each step with the matched torque by itself: on the slider without friction the estimate
    vanishes (bound 1e-6 N: the CSV holds 17 significant digits, so positions are rounded at ~1e-18 m, 1e3
    times below the slider test's rounding). With ``--velocity sampled`` (tau_{k-1} alone) it does not
    (> 1e-3 N); fed the matched torque by hand under ``--velocity sampled`` it vanishes again.
    """
    _, run = _random_torque_run("slider", 0.5)
    friction = tmp_path / "friction.yaml"
    friction.write_text("joints:\n  slider: {viscous: 0.0, coulomb: 0.0}\n")  # the simulated slider has none
    peaks = {}
    cases: tuple[tuple[str, np.ndarray, list[str]], ...] = (
        ("automatic", run.tau, []),
        ("raw", run.tau, ["--velocity", "sampled"]),
        ("by hand", matched_torque(run.tau, "central_difference"), ["--velocity", "sampled"]),
    )
    for label, effort, options in cases:
        log = tmp_path / f"{label.replace(' ', '_')}.csv"
        table = np.column_stack([run.t, run.q[:, 0], effort[:, 0]])
        np.savetxt(log, table, delimiter=",", header="t,position.slider,effort.slider", comments="", fmt="%.17g")
        out = tmp_path / f"{label.replace(' ', '_')}_estimate.npz"
        args = ["estimate", str(log), "--robot", "slider", "--gain", "30", "--friction", str(friction), *options]
        assert main([*args, "-o", str(out)]) == 0
        with np.load(out) as archive:
            peaks[label] = float(np.abs(archive["external_effort"][:-1]).max())
    assert "velocity differentiated" in capsys.readouterr().err
    assert peaks["automatic"] < 1e-6 and peaks["by hand"] < 1e-6
    assert peaks["raw"] > 1e-3
