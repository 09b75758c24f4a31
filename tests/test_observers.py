"""The observers' interface: timing, reset, batch vs sample-by-sample, saturation, errors, state isolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError, StabilityError

DT = 1e-3

OBSERVERS = [
    ("ndob", "backward_euler"),
    ("ndob", "exact"),
    ("ndob", "euler"),
    ("momentum", "exact"),
    ("momentum", "backward_euler"),
    ("momentum", "euler"),
]


def make(kind: str, discretization: str, robot: nldob.RobotModel, **kwargs) -> nldob.Observer:
    """An observer with a gain that is stable for every discretization on every test robot."""
    if kind == "ndob":
        lam_min = nldob.inertia_eigenvalue_range(robot, samples=10)[0]
        return nldob.NonlinearDisturbanceObserver(robot, 0.5 * lam_min / DT, DT, discretization, **kwargs)
    return nldob.MomentumObserver(robot, 30.0, DT, discretization, **kwargs)


@pytest.fixture(scope="module")
def logs(robots):
    """A short log per robot: sinusoidal torques about gravity, a constant push."""
    out = {}
    for name, robot in robots.items():
        rng = np.random.default_rng(1)
        q0 = robot.random_configuration(rng)
        scale = np.diag(robot.inertia(q0))
        phase = rng.uniform(0, 2 * np.pi, robot.nv)
        push = 3.0 * scale

        def torque(t, q, v, scale=scale, phase=phase, robot=robot):
            tau = robot.gravity(q) + scale * 5.0 * np.sin(4 * t + phase) - 2.0 * scale * v
            if robot.floating_base:
                tau[:6] = 0.0
            return tau

        out[name] = nldob.simulate(robot, torque, lambda t, push=push: push, q0, np.zeros(robot.nv), 0.3, DT)
    return out


@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"])
@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_estimate_row_k_equals_kth_update(robots, logs, name, kind, discretization):
    """estimate(Q, V, TAU)[k] is exactly the k-th update after a reset; the first update returns zero."""
    robot, log = robots[name], logs[name]
    batch = make(kind, discretization, robot).estimate(log.q, log.v, log.tau)
    observer = make(kind, discretization, robot)
    observer.reset(log.q[0], log.v[0])
    rows = np.array([observer.update(q, v, tau) for q, v, tau in zip(log.q, log.v, log.tau)])
    np.testing.assert_array_equal(batch, rows)
    np.testing.assert_array_equal(rows[0], np.zeros(robot.nv))
    assert batch.shape == (len(log.t), robot.nv)
    assert np.isfinite(batch).all()


def test_torque_enters_the_next_update_only(robots, logs):
    """tau_k does not affect the estimate at sample k, and does affect the one at k+1."""
    robot, log = robots["ur5"], logs["ur5"]
    observer = nldob.NonlinearDisturbanceObserver(robot, 50.0, DT)
    observer.reset()
    for q, v, tau in zip(log.q[:10], log.v[:10], log.tau[:10]):
        observer.update(q, v, tau)
    other = nldob.NonlinearDisturbanceObserver(robot, 50.0, DT)
    other.reset()
    for k, (q, v, tau) in enumerate(zip(log.q[:10], log.v[:10], log.tau[:10])):
        same = other.update(q, v, tau + (1.0 if k == 9 else 0.0))
    np.testing.assert_array_equal(same, observer.value)
    assert not np.allclose(
        other.update(log.q[10], log.v[10], log.tau[10]), observer.update(log.q[10], log.v[10], log.tau[10])
    )


def test_reset_with_initial_estimate(robots):
    """reset(d0=...) makes the first update return d0; reset() forgets the past."""
    slider = robots["slider"]
    observer = nldob.NonlinearDisturbanceObserver(slider, 80.0, DT)
    observer.reset(d0=[1.5])
    assert observer.update([0.0], [0.0], [0.0])[0] == 1.5
    observer.update([0.0], [0.0], [0.0])
    observer.reset()
    assert observer.update([0.0], [0.0], [0.0])[0] == 0.0
    with pytest.raises(DimensionError):
        observer.reset(q=[0.0, 1.0])


def test_reused_input_buffers_do_not_corrupt_the_state(robots, logs):
    """A control loop that refills the same arrays in place gets the same estimates as fresh arrays."""
    robot, log = robots["panda"], logs["panda"]
    fresh = nldob.NonlinearDisturbanceObserver(robot, 40.0, DT).estimate(log.q, log.v, log.tau)
    observer = nldob.NonlinearDisturbanceObserver(robot, 40.0, DT)
    q, v, tau = np.empty(robot.nq), np.empty(robot.nv), np.empty(robot.nv)
    out = []
    for k in range(len(log.t)):
        q[:], v[:], tau[:] = log.q[k], log.v[k], log.tau[k]
        out.append(observer.update(q, v, tau))
    np.testing.assert_array_equal(np.array(out), fresh)


def test_joint_angles_accepted_for_continuous_joints(robots, logs):
    """For continuous joints, logging angles (nv) or (cos, sin) pairs (nq) gives the same estimates."""
    robot, log = robots["double_pendulum_continuous"], logs["double_pendulum_continuous"]
    angles = np.array([robot.joint_angles(q) for q in log.q])
    observer = nldob.NonlinearDisturbanceObserver(robot, 1.0, DT)
    np.testing.assert_allclose(
        observer.estimate(angles, log.v, log.tau), observer.estimate(log.q, log.v, log.tau), atol=1e-9
    )
    observer.reset()
    assert observer.update(angles[0], log.v[0], log.tau[0]).shape == (2,)


def test_irregular_time_steps(robots, logs):
    """estimate(..., t=t) uses t's steps: equal to update(..., dt=Δt_k), and to the default for uniform t."""
    robot, log = robots["ur5"], logs["ur5"]
    observer = nldob.MomentumObserver(robot, 20.0, DT)
    np.testing.assert_allclose(
        observer.estimate(log.q, log.v, log.tau, t=log.t), observer.estimate(log.q, log.v, log.tau), atol=1e-9
    )
    keep = np.sort(np.random.default_rng(0).choice(len(log.t), size=len(log.t) // 2, replace=False))
    t = log.t[keep]
    for kind in (nldob.MomentumObserver(robot, 20.0, DT), nldob.NonlinearDisturbanceObserver(robot, 20.0, DT)):
        batch = kind.estimate(log.q[keep], log.v[keep], log.tau[keep], t=t)
        kind.reset()
        steps = np.diff(t, prepend=t[0] - DT)
        rows = [kind.update(q, v, tau, dt=h) for q, v, tau, h in zip(log.q[keep], log.v[keep], log.tau[keep], steps)]
        np.testing.assert_allclose(batch, np.array(rows), atol=1e-12)
    with pytest.raises(InvalidParameterError, match=r"t must increase strictly: t\[2\]"):
        observer.estimate(log.q[:3], log.v[:3], log.tau[:3], t=[0.0, 0.001, 0.001])


@pytest.mark.parametrize("kind", ["ndob", "momentum"])
def test_output_limit_clips_without_wind_up(robots, kind):
    """With limit L the output is exactly clip(unlimited estimate, ±L) at every sample: no wind-up.

    A 6 N push on the slider for 0.3 s, limit 4 N (the paper's): once the push
    ends the limited output follows the unlimited one at once, not after an
    unwinding delay.
    """
    slider = robots["slider"]
    log = nldob.simulate(
        slider,
        lambda t, q, v: -200.0 * q - 5 * v,
        lambda t: np.array([6.0 if 0.1 < t < 0.4 else 0.0]),
        [0.0],
        [0.0],
        0.7,
    )
    gain = 80.0 if kind == "ndob" else 80.0 / 0.416
    cls = nldob.NonlinearDisturbanceObserver if kind == "ndob" else nldob.MomentumObserver
    free = cls(slider, gain, DT).estimate(log.q, log.v, log.tau)
    limited = cls(slider, gain, DT, limit=4.0).estimate(log.q, log.v, log.tau)
    assert free.max() > 5.5
    np.testing.assert_array_equal(limited, np.clip(free, -4.0, 4.0))


def test_two_observers_do_not_share_state(robots, logs):
    """Two observers on one robot, updated in interleaved order, give what each gives alone."""
    robot, log = robots["panda"], logs["panda"]
    alone_a = nldob.NonlinearDisturbanceObserver(robot, 30.0, DT).estimate(log.q, log.v, log.tau)
    alone_b = nldob.MomentumObserver(robot, 20.0, DT).estimate(log.q, log.v, log.tau)
    a, b = nldob.NonlinearDisturbanceObserver(robot, 30.0, DT), nldob.MomentumObserver(robot, 20.0, DT)
    rows_a, rows_b = [], []
    for q, v, tau in zip(log.q, log.v, log.tau):
        rows_a.append(a.update(q, v, tau))
        robot.inertia(robot.random_configuration(np.random.default_rng(0)))  # the robot's own data is touched too
        rows_b.append(b.update(q, v, tau))
    np.testing.assert_array_equal(np.array(rows_a), alone_a)
    np.testing.assert_array_equal(np.array(rows_b), alone_b)


def test_both_observers_agree_in_one_dof(robots):
    """On the slider, NDOB with c = K m and the momentum observer with cut-off K are the same low-pass."""
    slider = robots["slider"]
    m, K = 0.416, 150.0
    log = nldob.simulate(
        slider, lambda t, q, v: -100 * q - 2 * v, lambda t: np.array([math.sin(9 * t)]), [0.0], [0.1], 1.0
    )
    ndob = nldob.NonlinearDisturbanceObserver(slider, K * m, DT, "exact").estimate(log.q, log.v, log.tau)
    momentum = nldob.MomentumObserver(slider, K, DT).estimate(log.q, log.v, log.tau)
    # both filter the same physical force, with second-order residuals that differ only where
    # Coulomb friction switches inside a step: there the NDOB takes f_c sgn(v_mid), the momentum
    # observer the mean of the end points' signs, up to f_c = 0.24 N apart for a step (two such
    # steps in a row when the handle sticks), each passed with gain 1 − exp(−K dt) = 0.14:
    # at most 2 f_c (1 − exp(−K dt)) = 0.067 N; elsewhere they agree to O(dt²)
    bound = 2 * slider.coulomb[0] * -math.expm1(-K * DT)
    assert np.abs(ndob - momentum).max() < bound
    assert np.sqrt(np.mean((ndob - momentum) ** 2)) < 0.01


# ------------------------------------------------------------------ errors
def test_parameter_errors(robots):
    """Gains and steps must be positive and finite; names must be known; unknown keywords are TypeErrors."""
    slider = robots["slider"]
    for bad in (0.0, -1.0, math.nan, math.inf, "x"):
        with pytest.raises(InvalidParameterError, match="gain"):
            nldob.NonlinearDisturbanceObserver(slider, bad)
        with pytest.raises(InvalidParameterError, match="dt"):
            nldob.NonlinearDisturbanceObserver(slider, 1.0, dt=bad)
    with pytest.raises(InvalidParameterError, match="gain"):
        nldob.MomentumObserver(slider, [-1.0])
    with pytest.raises(DimensionError, match=r"gain has shape \(2,\)"):
        nldob.MomentumObserver(slider, [1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="'rk4' is not one of"):
        nldob.NonlinearDisturbanceObserver(slider, 1.0, discretization="rk4")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="limit"):
        nldob.NonlinearDisturbanceObserver(slider, 1.0, limit=0.0)
    with pytest.raises(TypeError):
        nldob.NonlinearDisturbanceObserver(slider, gain=1.0, damping=2.0)  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="RobotModel"):
        nldob.NonlinearDisturbanceObserver("slider", 1.0)  # type: ignore[arg-type]
    with pytest.raises(StabilityError, match="gain \\* dt = 3"):
        nldob.MomentumObserver(slider, 3000.0, discretization="euler")


def test_input_errors_name_the_argument(robots):
    """Wrong shapes and NaN in update/estimate raise with the argument, its shape and the position."""
    ur5 = robots["ur5"]
    observer = nldob.NonlinearDisturbanceObserver(ur5, 10.0)
    q, v = np.zeros(6), np.zeros(6)
    with pytest.raises(DimensionError, match=r"tau has shape \(7,\), expected \(6,\)"):
        observer.update(q, v, np.zeros(7))
    with pytest.raises(NonFiniteError, match=r"v\[3\] is nan"):
        observer.update(q, [0, 0, 0, np.nan, 0, 0], np.zeros(6))
    with pytest.raises(DimensionError, match=r"Q has shape \(10, 7\), expected \(N, 6\)"):
        observer.estimate(np.zeros((10, 7)), np.zeros((10, 6)), np.zeros((10, 6)))
    with pytest.raises(DimensionError, match="TAU has 9 rows, expected 10"):
        observer.estimate(np.zeros((10, 6)), np.zeros((10, 6)), np.zeros((9, 6)))
    with pytest.raises(NonFiniteError, match=r"TAU\[4, 2\] is inf"):
        tau = np.zeros((10, 6))
        tau[4, 2] = np.inf
        observer.estimate(np.zeros((10, 6)), np.zeros((10, 6)), tau)
    with pytest.raises(InvalidParameterError, match="dt"):
        observer.update(q, v, v, dt=-1e-3)


@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_control_loop_apply_gives_the_same_estimates(robots, logs, kind, discretization):
    """update(q, v) then apply(tau) equals update(q, v, tau); apply also replaces a tau given too early.

    In a loop the torque of sample k is computed from the estimate of sample k, so it is
    only known after the update; the estimates must not depend on which way it arrives.
    """
    robot, log = robots["ur5"], logs["ur5"]
    reference = make(kind, discretization, robot).estimate(log.q, log.v, log.tau)
    two_phase, replaced = make(kind, discretization, robot), make(kind, discretization, robot)
    rows_a, rows_b = [], []
    for k, (q, v, tau) in enumerate(zip(log.q, log.v, log.tau)):
        rows_a.append(two_phase.update(q, v))
        two_phase.apply(tau)
        rows_b.append(replaced.update(list(q), list(v), np.full(robot.nv, 99.0)))  # slow path, a wrong torque ...
        replaced.apply(list(tau) if k % 2 else tau)  # ... replaced by the applied one
    np.testing.assert_array_equal(np.array(rows_a), reference)
    np.testing.assert_allclose(np.array(rows_b), reference, rtol=1e-12, atol=1e-12 * np.abs(reference).max())


def test_apply_errors(robots):
    """A missing apply, an apply before any sample, and a wrong torque raise the library's errors."""
    slider = robots["slider"]
    observer = nldob.NonlinearDisturbanceObserver(slider, 80.0)
    with pytest.raises(InvalidParameterError, match="needs a sample first"):
        observer.apply([0.0])
    observer.update([0.0], [0.0])
    with pytest.raises(DimensionError, match=r"tau has shape \(2,\)"):
        observer.apply([0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="call apply"):
        observer.update([0.0], [0.0])
    observer.apply([0.5])
    observer.update([0.0], [0.0], [0.0])
    observer.reset()
    observer.update(np.zeros(1), np.zeros(1))
    observer.reset()  # a reset forgets the pending torque
    observer.update(np.zeros(1), np.zeros(1), np.zeros(1))
