"""The observers' shared behaviour (nldob.observers.base), for every observer and discretization.

Timing, reset and apply, estimate against the update loop, saturation, state
isolation, determinism, and long runs with nothing pushing. The input checks are
in test_observer_checks.py.
"""

from __future__ import annotations

import math
import re
import threading

import numpy as np
import pytest
from _observers import DT, OBSERVERS, make, simulated_logs

import nldob
from nldob.exceptions import DimensionError, InvalidParameterError, NonFiniteError, StabilityError
from nldob.observers import Discretization


@pytest.fixture(scope="module")
def logs(robots):
    """A short log per robot (tests/_observers.py)."""
    return simulated_logs(robots)


@pytest.mark.slow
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


@pytest.mark.slow
def test_torque_enters_the_next_update_only(robots, logs):
    """tau_k does not affect the estimate at sample k, and does affect the one at k+1."""
    robot, log = robots["ur5"], logs["ur5"]
    observer = nldob.NonlinearDisturbanceObserver(robot, DT, gain=50.0)
    observer.reset()
    for q, v, tau in zip(log.q[:10], log.v[:10], log.tau[:10]):
        observer.update(q, v, tau)
    other = nldob.NonlinearDisturbanceObserver(robot, DT, gain=50.0)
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
    observer = nldob.NonlinearDisturbanceObserver(slider, DT, gain=80.0)
    observer.reset(d0=[1.5])
    assert observer.update([0.0], [0.0], [0.0])[0] == 1.5
    observer.update([0.0], [0.0], [0.0])
    observer.reset()
    assert observer.update([0.0], [0.0], [0.0])[0] == 0.0
    with pytest.raises(DimensionError):
        observer.reset(q=[0.0, 1.0])


def test_joint_angles_accepted_for_continuous_joints(robots, logs):
    """For continuous joints, logging angles (nv) or (cos, sin) pairs (nq) gives the same estimates."""
    robot, log = robots["double_pendulum_continuous"], logs["double_pendulum_continuous"]
    angles = np.array([robot.joint_angles(q) for q in log.q])
    observer = nldob.NonlinearDisturbanceObserver(robot, DT, gain=1.0)
    np.testing.assert_allclose(
        observer.estimate(angles, log.v, log.tau), observer.estimate(log.q, log.v, log.tau), atol=1e-9
    )
    observer.reset()
    assert observer.update(angles[0], log.v[0], log.tau[0]).shape == (2,)


@pytest.mark.slow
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
    free = cls(slider, DT, gain=gain).estimate(log.q, log.v, log.tau)
    limited = cls(slider, DT, gain=gain, limit=4.0).estimate(log.q, log.v, log.tau)
    assert free.max() > 5.5
    np.testing.assert_array_equal(limited, np.clip(free, -4.0, 4.0))


@pytest.mark.slow
def test_both_observers_agree_in_one_dof(robots):
    """On the slider, NDOB with c = K m and the momentum observer with cut-off K are the same low-pass."""
    slider = robots["slider"]
    m, K = 0.416, 150.0
    log = nldob.simulate(
        slider, lambda t, q, v: -100 * q - 2 * v, lambda t: np.array([math.sin(9 * t)]), [0.0], [0.1], 1.0
    )
    ndob = nldob.NonlinearDisturbanceObserver(slider, DT, gain=K * m, discretization="exact").estimate(
        log.q, log.v, log.tau
    )
    momentum = nldob.MomentumObserver(slider, DT, gain=K).estimate(log.q, log.v, log.tau)
    # both filter the same physical force, with second-order residuals that differ only where
    # Coulomb friction switches inside a step: there the NDOB takes f_c sgn(v_mid), the momentum
    # observer the mean of the end points' signs, up to f_c = 0.24 N apart for a step (two such
    # steps in a row when the handle sticks), each passed with gain 1 − exp(−K dt) = 0.14:
    # at most 2 f_c (1 − exp(−K dt)) = 0.067 N; elsewhere they agree to O(dt²)
    bound = 2 * slider.coulomb[0] * -math.expm1(-K * DT)
    assert np.abs(ndob - momentum).max() < bound
    assert np.sqrt(np.mean((ndob - momentum) ** 2)) < 0.01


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


# ------------------------------------------------------ the caller's arrays
@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_caller_arrays_are_not_kept(robots, logs, kind, discretization):
    """Neither the caller's input buffers nor the returned arrays alias the observer's state.

    A control loop that refills the same arrays in place, and writes garbage into
    them and into each returned estimate after the call, gets exactly the estimates
    of a batch run.
    """
    robot, log = robots["panda"], logs["panda"]
    expected = make(kind, discretization, robot).estimate(log.q, log.v, log.tau)
    observer = make(kind, discretization, robot)
    q, v, tau = np.empty(robot.nq), np.empty(robot.nv), np.empty(robot.nv)
    got = []
    for k in range(len(log.t)):
        q[:], v[:], tau[:] = log.q[k], log.v[k], log.tau[k]
        d = observer.update(q, v, tau)
        got.append(d.copy())
        q[:], v[:], tau[:], d[:] = 1e3, -1e3, 1e3, 1e6  # garbage written after the call
    np.testing.assert_array_equal(np.array(got), expected)
    np.testing.assert_array_equal(observer.value, expected[-1])


def test_observers_share_no_state(robots, logs):
    """Interleaved observers on one model, with calls to the model and another observer in between, match each alone."""
    robot, log = robots["ur5"], logs["ur5"]
    kinds = [make(kind, discretization, robot) for kind, discretization in OBSERVERS]
    alone = [obs.estimate(log.q, log.v, log.tau) for obs in kinds]
    observers = [make(kind, discretization, robot) for kind, discretization in OBSERVERS]
    other = nldob.NonlinearDisturbanceObserver(robot, gain=100.0)  # fed different data in between
    backwards = slice(None, None, -1)
    together = [np.empty_like(a) for a in alone]
    for k in range(len(log.t)):
        for out, obs in zip(together, observers, strict=True):
            out[k] = obs.update(log.q[k], log.v[k], log.tau[k])
            robot.inertia(log.q[backwards][k])  # the robot's own data is touched too
            other.update(log.q[backwards][k], log.v[backwards][k], log.tau[k])
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a, b)


def gravity_and_damping(robot: nldob.RobotModel):
    """The controller tau = G(q) - 5 v."""
    return lambda t, q, v: robot.gravity(q) - 5.0 * v


@pytest.mark.slow
@pytest.mark.parametrize("cls", [nldob.NonlinearDisturbanceObserver, nldob.MomentumObserver])
def test_deterministic_bit_for_bit(cls):
    """Two runs (fresh observers, fresh simulations) give identical bits."""
    runs = []
    for _ in range(2):
        robot = nldob.load_robot("ur5")
        q0 = np.array([0.0, -1.2, 1.5, -1.0, -1.57, 0.0])
        traj = nldob.simulate(
            robot,
            gravity_and_damping(robot),
            lambda t: np.full(6, math.sin(5 * t)),
            q0,
            np.zeros(6),
            0.3,
        )
        runs.append((traj, cls(robot, gain=100.0).estimate(traj.q, traj.v, traj.tau)))
    (traj_a, est_a), (traj_b, est_b) = runs
    np.testing.assert_array_equal(traj_a.q, traj_b.q)
    np.testing.assert_array_equal(est_a, est_b)


# ------------------------------------------------------------- long runs
def _slider_at_work(n: int, dt: float = DT):
    """The slider oscillating (2 Hz, 1 cm) with the exact model torque: nothing pushes, d = 0.

    The phase keeps the velocity's zero crossings off the samples, where the sign of a
    rounded cos(ωt) ≈ 0 (and with it the logged Coulomb torque) would differ from period
    to period. Returns the robot, the log, and the first-order bound on the smooth part
    of a step's residual (see :func:`test_long_run_no_drift`).
    """
    robot = nldob.load_robot("slider")
    t = dt * np.arange(n)
    omega, amplitude, phase = 2.0 * math.pi * 2.0, 0.01, 0.3
    x, v, a = (
        amplitude * np.sin(omega * t + phase),
        amplitude * omega * np.cos(omega * t + phase),
        -amplitude * omega**2 * np.sin(omega * t + phase),
    )
    mass = robot.inertia([0.0])[0, 0]
    tau = mass * a + robot.viscous[0] * v + robot.coulomb[0] * np.sign(v)
    smooth = (mass * amplitude * omega**3 + robot.viscous[0] * amplitude * omega**2) * dt / 2
    return robot, x[:, None], v[:, None], tau[:, None], mass, smooth


@pytest.mark.slow
def test_long_run_no_drift():
    """10^6 NDOB updates with nothing pushing stay finite, within the bound theory gives, and drift-free.

    Bound. The estimate is a low-pass of each step's residual d̄_k (d = 0 here), with
    per-step gain g = α/(m + α) (backward Euler, α = c Δt; the impulse response is
    g (1 − g)^j ≥ 0, summing to 1). The residual has two parts: the logged torque is
    held over the step while Δv/Δt is its mean acceleration, a smooth error of at most
    ε = (m A ω³ + b A ω²) Δt/2 (first order; the second-order remainder is ωΔt/3 ≈ 0.4 %
    of it, covered by 10 %); and at a velocity reversal in the first half of a step,
    f_c sgn(ṽ) differs from the logged f_c sgn(v_{k-1}) by 2 f_c for that one step
    (reversals are 250 steps apart, so earlier ones have decayed by (1 − g)^250 ≈ 1e-19).
    So |d̂| ≤ 2 f_c g + 1.1 ε = 0.082 N (measured: 0.077 N; 2 f_c alone would be 0.48 N).
    Drift: the motion is periodic with 500 samples a period, so the mean over 200 whole
    periods after the transient (samples 1e5..2e5) and at the end agree to round-off (1e-9 N).
    """
    n = 10**6
    robot, Q, V, TAU, mass, smooth = _slider_at_work(n)
    gain = 2 * math.pi * 30 * mass
    estimate = nldob.NonlinearDisturbanceObserver(robot, gain=gain).estimate(Q, V, TAU)
    alpha = gain * DT
    bound = 2 * robot.coulomb[0] * alpha / (mass + alpha) + 1.1 * smooth
    assert estimate.shape == (n, 1) and np.isfinite(estimate).all()
    assert np.abs(estimate).max() <= bound
    assert np.abs(estimate).max() > 0.5 * bound  # the reversals do show: the bound is not vacuous
    assert abs(estimate[100_000:200_000].mean() - estimate[-100_000:].mean()) < 1e-9


def test_long_run_momentum_observer():
    """10^5 momentum-observer updates on the same data: finite, within theory's bound, no drift (1e-9 N).

    As for the NDOB (:func:`test_long_run_no_drift`), with the filter gain g = 1 − e^{−K Δt}
    and the trapezoidal friction term ½(F_{k-1} + F_k): at a reversal it is 0 against the
    logged f_c sgn(v_{k-1}), an error of f_c for one step, so |r| ≤ f_c g + 1.1 ε = 0.047 N
    (measured: 0.042 N).
    """
    n = 10**5
    robot, Q, V, TAU, _, smooth = _slider_at_work(n)
    cutoff = 2 * math.pi * 30
    estimate = nldob.MomentumObserver(robot, gain=cutoff).estimate(Q, V, TAU)
    bound = robot.coulomb[0] * -math.expm1(-cutoff * DT) + 1.1 * smooth
    assert np.isfinite(estimate).all() and np.abs(estimate).max() <= bound
    assert np.abs(estimate).max() > 0.5 * bound
    assert abs(estimate[10_000:50_000].mean() - estimate[-40_000:].mean()) < 1e-9


def test_on_unstable_may_be_reassigned(robots):
    """After on_unstable = "warn", forward Euler past its bound warns instead of raising; other values are refused."""
    slider = robots["slider"]
    mass = slider.inertia([0.0])[0, 0]
    ndob = nldob.NonlinearDisturbanceObserver(
        slider, DT, gain=1.9 * mass / DT, discretization="euler"
    )  # c dt / m = 1.9: stable
    ndob.update([0.0], [0.0], [0.0])
    with pytest.raises(StabilityError):
        ndob.update([0.0], [0.0], [0.0], dt=1.2 * DT)  # 2.28
    ndob.on_unstable = "warn"
    with pytest.warns(nldob.StabilityWarning):
        ndob.update([0.0], [0.0], [0.0], dt=1.2 * DT)
    momentum = nldob.MomentumObserver(slider, DT, gain=1500.0, discretization="euler")  # K dt = 1.5
    with pytest.raises(StabilityError):
        momentum.gain = 2500.0
    assert momentum.gain[0] == 1500.0  # the refused gain changed nothing
    momentum.on_unstable = "warn"
    with pytest.warns(nldob.StabilityWarning):
        momentum.gain = 2500.0
    for obs in (ndob, momentum):
        with pytest.raises(InvalidParameterError, match="on_unstable"):
            obs.on_unstable = "ignore"  # type: ignore[assignment]


# ------------------------------------------------------- derived velocities
def _random_torque_run(robot: nldob.RobotModel, n: int, scale: float, seed: int = 0):
    """Joint positions under random torques held over each period (zero-order hold), no external force.

    The law reads the held torque by floor(t / DT), so RK4's intermediate stages of one period see that
    period's torque; gravity is held too, so the arm wanders about its start. The first torque is zero: the
    robot is at rest before and at t = 0, as the matched torque's start (tau_{-1} = tau_0) assumes.
    """
    rng = np.random.default_rng(seed)
    torques = scale * rng.normal(size=(n, robot.nv))
    torques[0] = 0.0
    q0 = robot.neutral() if robot.nq == 1 else robot.random_configuration(rng)
    gravity = robot.gravity(q0)

    def law(t, q, v):
        return gravity + torques[min(math.floor(t / DT + 1e-9), n - 1)]

    zero = np.zeros(robot.nv)
    return nldob.simulate(robot, law, lambda t: zero, q0, zero, (n - 1) * DT, DT, substeps=4)


def _derived(run, scheme: str):
    """Backward differences (q_k - q_{k-1}) / dt, or central (q_{k+1} - q_{k-1}) / 2 dt, of joint positions."""
    q = run.q
    if scheme == "backward_difference":
        return np.vstack([np.zeros((1, q.shape[1])), np.diff(q, axis=0) / DT])
    v = np.zeros_like(q)
    v[1:-1] = (q[2:] - q[:-2]) / (2 * DT)
    return v


@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
@pytest.mark.parametrize("scheme", ["backward_difference", "central_difference"])
def test_derived_velocity_estimate_equals_the_updates(robots, logs, kind, discretization, scheme):
    """With velocity= set, estimate row k is still the k-th update bit for bit (one matched-torque formula)."""
    robot, run = robots["ur5"], logs["ur5"]
    batch = make(kind, discretization, robot, velocity=scheme).estimate(run.q, run.v, run.tau)
    observer = make(kind, discretization, robot, velocity=scheme)
    rows = np.array([observer.update(q, v, tau) for q, v, tau in zip(run.q, run.v, run.tau)])
    np.testing.assert_array_equal(batch, rows)
    follow_on = make(kind, discretization, robot, velocity=scheme)
    follow_on.estimate(run.q[:100], run.v[:100], run.tau[:100])
    np.testing.assert_array_equal(follow_on.update(run.q[100], run.v[100], run.tau[100]), rows[100])


def test_matched_torque_removes_the_half_sample_error_on_the_slider():
    """On the frictionless slider derived velocities with the matched torque leave no spurious force.

    The slider is m q'' = tau exactly; paired with tau_{k-1} alone the differences leave about
    |tau_{k-1} - tau_{k-2}| / 2 per step, filtered. RK4 is exact for a mass under a held force, so only
    rounding remains with the matched torque (bound 1e-9 N, against 0.3 N RMS of torque); the misaligned
    pairing is at least a thousand times larger.
    """
    slider = nldob.load_robot("slider")
    slider.set_friction(viscous=0.0, coulomb=0.0)
    run = _random_torque_run(slider, 400, scale=0.3)
    for scheme in ("backward_difference", "central_difference"):
        v = _derived(run, scheme)
        inside = slice(20, -1)  # after the start (v_0 is not a difference), before the one-sided end
        for kind in ("ndob", "momentum"):
            matched = make(kind, "exact", slider, velocity=scheme).estimate(run.q, v, run.tau)
            misaligned = make(kind, "exact", slider).estimate(run.q, v, run.tau)
            assert np.abs(matched[inside]).max() < 1e-9, (scheme, kind)
            assert np.sqrt(np.mean(misaligned[inside] ** 2)) > 1e-3 * 0.3, (scheme, kind)


@pytest.mark.parametrize("kind", ["ndob", "momentum"])
def test_matched_torque_helps_on_a_multi_joint_arm(kind):
    """On a UR5, backward differences with the matched torque: a twentieth of the tau_{k-1} pairing's error.

    Random torques, no external force. The pairing is exact only for a double integrator; D(q), C(q, v) v
    and G(q) vary over the window, so a residual remains: measured 0.001 (NDOB) and 0.009 (momentum) of the
    misaligned RMS; the bound is 0.05.
    """
    ur5 = nldob.load_robot("ur5")
    run = _random_torque_run(ur5, 400, scale=2.0)
    v = _derived(run, "backward_difference")
    matched = make(kind, "exact", ur5, velocity="backward_difference").estimate(run.q, v, run.tau)[50:]
    misaligned = make(kind, "exact", ur5).estimate(run.q, v, run.tau)[50:]
    assert np.sqrt(np.mean(matched**2)) < 0.05 * np.sqrt(np.mean(misaligned**2))


def test_velocity_option_checks_and_control_loops(robots, logs):
    """An unknown scheme is refused, central differences need tau in update(), backward ones suit a control loop.

    In the loop, update(q, v) then apply(tau) gives the estimates of update(q, v, tau).
    """
    robot, run = robots["ur5"], logs["ur5"]
    with pytest.raises(InvalidParameterError, match="velocity"):
        make("ndob", "exact", robot, velocity="forward_difference")
    central = make("momentum", "exact", robot, velocity="central_difference")
    central.update(run.q[0], run.v[0], run.tau[0])
    with pytest.raises(InvalidParameterError, match="give tau to update"):
        central.update(run.q[1], run.v[1])
    assert central.velocity == "central_difference"
    loop = make("ndob", "backward_euler", robot, velocity="backward_difference")
    given = make("ndob", "backward_euler", robot, velocity="backward_difference")
    for q, v, tau in zip(run.q[:60], run.v[:60], run.tau[:60]):
        estimate = loop.update(q, v)
        loop.apply(tau)
        np.testing.assert_array_equal(estimate, given.update(q, v, tau))


# ------------------------------------------------ rejected calls change nothing
def _twins(kind: str, discretization: Discretization, robot: nldob.RobotModel, log, samples: int):
    """Two observers fed the same first ``samples`` samples."""
    pair = (make(kind, discretization, robot), make(kind, discretization, robot))
    for obs in pair:
        for k in range(samples):
            obs.update(log.q[k], log.v[k], log.tau[k])
    return pair


def _same_from_now_on(a: nldob.Observer, b: nldob.Observer, log, start: int) -> None:
    """The full state of ``a`` and ``b`` agrees: every later update returns the same bits."""
    np.testing.assert_array_equal(a.value, b.value)
    for k in range(start, start + 5):
        np.testing.assert_array_equal(
            a.update(log.q[k], log.v[k], log.tau[k]), b.update(log.q[k], log.v[k], log.tau[k])
        )


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow warnings inside the dynamics
@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
@pytest.mark.parametrize(("argument", "huge"), [(1, 1e200), (1, -1e300), (2, 1e308), (2, -1e300)])
def test_overflow_is_an_error_naming_the_input_and_changes_nothing(robots, logs, kind, discretization, argument, huge):
    """A huge finite input gives finite estimates or NonFiniteError naming it, never NaN; a refusal keeps the state.

    A velocity of 1e200 overflows C(q, v) v, so it is refused (forward Euler
    evaluates the dynamics at the previous sample: for the NDOB the next update is the
    one refused); a torque enters linearly and may give a finite answer.
    """
    robot, log = robots["ur5"], logs["ur5"]
    a, b = _twins(kind, discretization, robot, log, 5)
    sample = [log.q[5].copy(), log.v[5].copy(), log.tau[5].copy()]
    sample[argument][2] = huge
    samples = [tuple(sample)] + [(log.q[k], log.v[k], log.tau[k]) for k in range(6, 9)]
    refused = None
    for k, values in enumerate(samples):
        try:
            assert np.isfinite(a.update(*values)).all()
        except NonFiniteError as error:
            refused = k
            assert re.search(
                rf"not finite.*{('q', 'v', 'tau')[argument]}\[2\] = {re.escape(f'{huge:.6g}')}", str(error)
            )
            break
        b.update(*values)
    np.testing.assert_array_equal(a.value, b.value)
    if argument == 1:
        assert refused == (1 if (kind, discretization) == ("ndob", "euler") else 0)
    if refused == 0:  # the huge sample itself was refused: nothing of it is kept
        _same_from_now_on(a, b, log, 6)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
@pytest.mark.parametrize("irregular", [False, True])
def test_batch_estimate_that_fails_part_way_leaves_the_observer_as_before(
    robots, logs, kind, discretization, irregular
):
    """An estimate that overflows at row 12 raises naming the row and leaves the observer as before the call."""
    robot, log = robots["ur5"], logs["ur5"]
    a, b = _twins(kind, discretization, robot, log, 5)
    V = log.v[:30].copy()
    V[12, 1] = 1e300
    t = log.t[:30] if irregular else None
    with pytest.raises(NonFiniteError, match=r"row 1[23] is not finite.*v\[1\] = 1e\+300 at row 12"):
        a.estimate(log.q[:30], V, log.tau[:30], t=t)
    _same_from_now_on(a, b, log, 5)


def test_forward_euler_unstable_part_way_leaves_the_observer_as_before(robots, logs):
    """Forward Euler past its bound at one configuration of a batch raises StabilityError; the observer is as before."""
    robot, log = robots["panda"], logs["panda"]  # lambda_min(D) varies by 0.85-1.3 times its neutral value
    rng = np.random.default_rng(3)
    lowest = np.linalg.eigvalsh(robot.inertia(robot.neutral()))[0]
    gain = 1.9 * lowest / DT  # stable at the neutral configuration
    weak = next(q for q in (robot.random_configuration(rng) for _ in range(500)) if _lam_min(robot, q) < 0.9 * lowest)
    a, b = (nldob.NonlinearDisturbanceObserver(robot, DT, gain=gain, discretization="euler") for _ in range(2))
    Q = np.repeat(robot.neutral()[None], 40, axis=0)
    Q[25] = weak
    zeros = np.zeros((40, robot.nv))
    for obs in (a, b):
        obs.update(Q[0], zeros[0], zeros[0])
        obs.update(Q[1], zeros[1], log.tau[1])
    with pytest.raises(StabilityError, match="unstable"):
        a.estimate(Q, zeros, zeros)
    for k in range(2, 6):
        np.testing.assert_array_equal(a.update(Q[k], zeros[k], log.tau[k]), b.update(Q[k], zeros[k], log.tau[k]))


def _lam_min(robot: nldob.RobotModel, q: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(robot.inertia(q))[0])


@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_estimate_of_no_samples(robots, kind, discretization):
    """An estimate of zero samples, with or without t = [], is an empty (0, nv) array, not an IndexError."""
    robot = robots["ur5"]
    obs = make(kind, discretization, robot)
    empty = np.zeros((0, robot.nv))
    times: tuple[list[float] | None, ...] = (None, [])
    for t in times:
        assert obs.estimate(empty, empty, empty, t=t).shape == (0, robot.nv)


@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_observers_of_one_robot_run_in_parallel_threads(robots, logs, kind, discretization):
    """Two threads, each with its own observer of one RobotModel, give the bits of the sequential runs (own Data)."""
    robot, log = robots["panda"], logs["panda"]
    expected = make(kind, discretization, robot).estimate(log.q, log.v, log.tau)
    results: dict[int, np.ndarray] = {}

    def run(index: int) -> None:
        obs = make(kind, discretization, robot)
        results[index] = np.array([obs.update(q, v, tau) for q, v, tau in zip(log.q, log.v, log.tau, strict=True)])

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for index in range(2):
        np.testing.assert_array_equal(results[index], expected)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(("kind", "discretization"), OBSERVERS)
def test_a_huge_first_sample_never_gives_nan(robots, logs, kind, discretization):
    """A first sample of 1e200 (no step to evaluate) is refused now or at the next update; no NaN; reset recovers."""
    robot, log = robots["ur5"], logs["ur5"]
    obs, twin = make(kind, discretization, robot), make(kind, discretization, robot)
    huge = np.full(robot.nv, 1e200)
    with pytest.raises(NonFiniteError, match="not finite"):
        for k in range(3):
            assert np.isfinite(obs.update(log.q[k], huge if k == 0 else log.v[k], log.tau[k])).all()
    obs.reset()
    _same_from_now_on(obs, twin, log, 0)


def _family(robot: nldob.RobotModel) -> list[nldob.Observer]:
    """One of each observer of the family beyond the NDOB and the momentum observer, at 10 Hz."""
    return [
        nldob.HigherOrderDisturbanceObserver(robot, DT, bandwidth_hz=10.0, order=2),
        nldob.KalmanDisturbanceObserver(robot, DT, torque_noise=0.1, velocity_noise=0.01, disturbance_rate=50.0),
        nldob.SlidingModeObserver(robot, DT, rate_bound=50.0),
    ]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("which", range(3))
def test_family_rejected_calls_change_nothing(robots, logs, which):
    """The higher-order, Kalman and super-twisting observers also leave no trace of a refused sample.

    A velocity of 1e200 overflows C(q, v) v: the update raises NonFiniteError (or, were it finite, is simply
    taken by both twins); the twin that never saw it then agrees bit for bit on every later update.
    """
    robot, log = robots["ur5"], logs["ur5"]
    a, b = _family(robot)[which], _family(robot)[which]
    for obs in (a, b):
        for k in range(5):
            obs.update(log.q[k], log.v[k], log.tau[k])
    huge = log.v[5].copy()
    huge[2] = 1e200
    try:
        estimate = a.update(log.q[5], huge, log.tau[5])
    except NonFiniteError as error:
        assert "not finite" in str(error)
    else:  # the super-twisting estimate moves by at most k2 dt per step: finite whatever the residual
        assert np.isfinite(estimate).all()
        b.update(log.q[5], huge, log.tau[5])
    _same_from_now_on(a, b, log, 6)
