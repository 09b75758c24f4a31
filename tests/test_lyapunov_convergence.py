r"""The Lyapunov-convergence suite: the paper's stability claims, checked on every test robot.

Gupta & O'Malley (Sec. 2) show that with :math:`L = c D^{-1}` the estimation
error :math:`e = d - \hat d` obeys :math:`\dot e = -c D^{-1} e` for constant
:math:`d`, and that :math:`V = \tfrac12 e^\top e` has
:math:`\dot V = -c\,e^\top D^{-1} e < 0` (Eq. 13-14). The tests below check, in
order:

1. continuous time, with the paper's z-form observer integrated alongside the
   robot (scipy's Radau, independent of the library's observers): Eq. 14 holds
   along the trajectory, the error stays under ‖e(0)‖ exp(−c t/λmax), and for
   time-varying d under the input-to-state bound λmax sup‖ḋ‖/c;
2. discrete time, closed loop (robot simulated by :func:`nldob.simulate`): the
   library's observers' measured decay of V per step lies within the bounds of
   their discretization's contraction along the eigenvalues of D, they stay
   under the discrete envelope, and V does not increase above the residual floor;
3. discrete time, the discretizations: forward Euler diverges exactly past
   c dt/λmin = 2, the default is stable and converges 100x past it, and at
   very high gain tends to the finite-difference inverse-dynamics residual;
4. the 1-DOF slider: the estimate is the first-order low-pass c/m of the force.

Discrete envelopes. With D frozen over a step (at its midpoint), both stable NDOB steps give
:math:`e_k = A_k e_{k-1} + (I - A_k) w_k` (constant d), where
:math:`w_k = d - \bar d_k` is the one-step residual error and :math:`A_k` has
eigenvalues :math:`a(\lambda) = \lambda/(\lambda+\alpha)` (backward Euler) or
:math:`e^{-\alpha/\lambda}` (exact), :math:`\alpha = c\,\Delta t`. Hence
:math:`\|e_k\| \le a^k\|e_0\| + \tfrac{b}{1-a}\sup\|w\|` with
:math:`a = a(\lambda_{\max})`, :math:`b = 1 - a(\lambda_{\min})` over the
trajectory: a bound the tests compute from the simulated data, not a fitted
tolerance.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import nldob
from nldob.exceptions import StabilityError, StabilityWarning

DT = 1e-3
DURATION = 1.2


# ----------------------------------------------------------------- helpers
def controller(robot: nldob.RobotModel, q_ref: np.ndarray):
    """Computed-torque tracking of q_ref ⊕ 0.3 sin(3t); a free-flyer base is left unactuated."""
    rng = np.random.default_rng(7)
    direction = rng.normal(size=robot.nv)

    def torque(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        target = pin.integrate(robot.model, q_ref, 0.3 * math.sin(3.0 * t) * direction)
        acceleration = 100.0 * pin.difference(robot.model, q, target) - 20.0 * v
        if robot.floating_base:
            acceleration[:6] = 0.0
        tau: np.ndarray = robot.nonlinear_effects(q, v) + robot.friction(v) + robot.inertia(q) @ acceleration
        if robot.floating_base:
            tau[:6] = 0.0
        return tau

    return torque


def constant_torque(robot: nldob.RobotModel, rng: np.random.Generator) -> np.ndarray:
    """A constant external torque sized per joint by its inertia: it alone would accelerate each by 5-10 /s²."""
    size = 10.0 * np.diag(robot.inertia(robot.neutral()))
    torque: np.ndarray = size * rng.uniform(0.5, 1.0, robot.nv) * rng.choice([-1.0, 1.0], robot.nv)
    return torque


def held(value: np.ndarray):
    """The external law d(t) = ``value``."""
    return lambda t: value


def midpoints(robot: nldob.RobotModel, log: nldob.Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Configurations and velocities halfway through each step (row k: step k−1 → k; row 0 repeats sample 0)."""
    q_mid = np.array([log.q[0]] + [pin.interpolate(robot.model, a, b, 0.5) for a, b in zip(log.q[:-1], log.q[1:])])
    v_mid = np.vstack([log.v[:1], 0.5 * (log.v[:-1] + log.v[1:])])
    return q_mid, v_mid


def residuals(robot: nldob.RobotModel, log: nldob.Trajectory, at_midpoint: bool = True) -> np.ndarray:
    """d̄_k = D(v_k − v_{k-1})/dt + C v + G + F − τ_{k-1}, terms at the step's midpoint or sample k−1 (row 0 unused)."""
    q_mid, v_mid = (
        midpoints(robot, log)
        if at_midpoint
        else (np.vstack([log.q[:1], log.q[:-1]]), np.vstack([log.v[:1], log.v[:-1]]))
    )
    out = np.zeros_like(log.v)
    for k in range(1, len(log.t)):
        q, v = q_mid[k], v_mid[k]
        dv = log.v[k] - log.v[k - 1]
        out[k] = robot.inertia(q) @ dv / DT + robot.nonlinear_effects(q, v) + robot.friction(v) - log.tau[k - 1]
    return out


def eigenvalue_range(robot: nldob.RobotModel, log: nldob.Trajectory) -> tuple[float, float]:
    """Extreme eigenvalues of D over the samples and the steps' midpoints (where the observers take D)."""
    configurations = np.vstack([log.q, midpoints(robot, log)[0]])
    values = np.array([np.linalg.eigvalsh(robot.inertia(q))[[0, -1]] for q in configurations])
    return float(values[:, 0].min()), float(values[:, 1].max())


def gain_for(robot: nldob.RobotModel) -> float:
    """Slowest direction at 3 Hz: the fastest then runs far beyond the forward-Euler bound on most robots."""
    return nldob.gain_for_bandwidth(robot, 3.0, samples=20).gain


# ---------------------------------------------- 1. continuous-time Lyapunov
def continuous_observer_run(robot, gain, external, duration=0.6, samples=600):
    """Integrate robot + the paper's z-observer (Eq. 2, 5, 11, 12) with scipy's Radau; sample e(t).

    The observer ODE is stiff (rates c/λ span cond(D), up to ~1e4), hence an
    implicit solver. The configuration is integrated in local coordinates x
    around q0, q = q0 ⊕ x, with ẋ = (∂(q0 ⊕ x)/∂x)⁻¹ v (pinocchio.dIntegrate), so
    continuous joints and the free flyer are handled exactly.

    Returns:
        t, e(t) = d − (z + c q̇), D(q(t)), and ė(t) implied by the z-observer's own rates.
    """
    model, nv = robot.model, robot.nv
    rng = np.random.default_rng(3)
    q0 = robot.random_configuration(rng)
    torque = controller(robot, q0.copy())

    def unpack(y):
        x, v, z = y[:nv], y[nv : 2 * nv], y[2 * nv :]
        return pin.integrate(model, q0, x), x, v, z

    def rates(t, y):
        q, x, v, z = unpack(y)
        tau = torque(t, q, v)
        a = robot.forward_dynamics(q, v, tau, external(t))
        J = pin.dIntegrate(model, q0, x, pin.ArgumentPosition.ARG1)
        D = robot.inertia(q)
        h_terms = robot.nonlinear_effects(q, v) + robot.friction(v)
        z_dot = gain * np.linalg.solve(D, -z + h_terms - tau - gain * v)  # z' = -Lz + L(Cv + G + F - τ - cv)
        return np.concatenate([np.linalg.solve(J, v), a, z_dot]), a, z_dot

    def stiff_part(t, y):
        """The Newton iterations' Jacobian: only the stiff blocks ∂ż/∂z = −cD⁻¹, ∂ż/∂v ≈ −c²D⁻¹, ∂ẋ/∂v ≈ I."""
        q = unpack(y)[0]
        L = gain * np.linalg.inv(robot.inertia(q))
        jac = np.zeros((3 * nv, 3 * nv))
        jac[:nv, nv : 2 * nv] = np.eye(nv)
        jac[2 * nv :, nv : 2 * nv] = -gain * L
        jac[2 * nv :, 2 * nv :] = -L
        return jac

    y0 = np.concatenate([np.zeros(nv), np.zeros(nv), np.zeros(nv)])  # v(0) = 0, d_hat(0) = z(0) = 0
    times = np.linspace(0.0, duration, samples + 1)
    solution = solve_ivp(
        lambda t, y: rates(t, y)[0],
        (0.0, duration),
        y0,
        method="Radau",
        t_eval=times,
        rtol=1e-9,
        atol=1e-11,
        jac=stiff_part,
    )
    assert solution.success, solution.message
    errors, inertias, error_rates, scales = [], [], [], []
    for t, y in zip(solution.t, solution.y.T):
        q, _, v, z = unpack(y)
        _, a, z_dot = rates(t, y)
        errors.append(external(t) - (z + gain * v))
        inertias.append(robot.inertia(q))
        d_dot = (external(t + 1e-7) - external(t - 1e-7)) / 2e-7
        error_rates.append(d_dot - (z_dot + gain * a))  # ė = ḋ − (ż + c q̈)
        scales.append(max(np.abs(z_dot).max(), np.abs(gain * a).max()))
    return solution.t, np.array(errors), np.array(inertias), np.array(error_rates), np.array(scales)


CONTINUOUS = ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"]


@pytest.fixture(scope="module")
def continuous_runs(robots):
    """One continuous-time run per robot with a constant external torque."""
    out = {}
    for name in CONTINUOUS:
        robot = robots[name]
        d = constant_torque(robot, np.random.default_rng(11))
        gain = gain_for(robot)
        out[name] = (gain, *continuous_observer_run(robot, gain, held(d)))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", CONTINUOUS)
def test_error_dynamics_and_lyapunov_derivative_match_eq10_and_eq14(continuous_runs, name):
    """Along the trajectory the z-observer's rates give ė = −c D⁻¹ e (Eq. 10) and V̇ = −c eᵀD⁻¹e < 0 (Eq. 14).

    ė comes from the simulated plant's acceleration and the observer's ż, so
    this checks the paper's derivation (Eq. 5-12) term by term, friction
    included; the two sides are computed by different algebra, agreeing to
    round-off: 1e-9 of the largest term that cancels in ė = ḋ − ż − c q̈.
    """
    gain, _, e, D, e_dot, scales = continuous_runs[name]
    for ek, Dk, ek_dot, scale in zip(e, D, e_dot, scales):
        predicted = -gain * np.linalg.solve(Dk, ek)
        np.testing.assert_allclose(ek_dot, predicted, rtol=1e-8, atol=1e-9 * scale + 1e-12)
        if ek @ ek > 1e-20:
            assert ek @ ek_dot < 0  # V̇ = eᵀė


@pytest.mark.slow
@pytest.mark.parametrize("name", CONTINUOUS)
def test_error_under_exponential_envelope_and_v_decreasing(continuous_runs, name):
    """‖e(t)‖ ≤ ‖e(0)‖ exp(−c t/λmax) with λmax the largest eigenvalue met so far, and V never increases.

    The slack (1e-6 relative, 1e-9 of ‖e(0)‖ absolute) covers the Radau solution's
    tolerances (rtol 1e-9, atol 1e-11).
    """
    gain, t, e, D, _, _ = continuous_runs[name]
    norms = np.linalg.norm(e, axis=1)
    lam_max = np.maximum.accumulate([np.linalg.eigvalsh(Dk)[-1] for Dk in D])
    envelope = norms[0] * np.exp(-gain * t / lam_max)
    assert (norms <= envelope * (1 + 1e-6) + 1e-9 * norms[0]).all()
    assert (np.diff(norms) <= 1e-9 * norms[0]).all()
    assert norms[-1] < 1e-3 * norms[0]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["slider", "ur5", "double_pendulum_continuous"])
def test_time_varying_torque_stays_within_input_to_state_bound(robots, name):
    """For d(t) with bounded ḋ, after the transient ‖e‖ ≤ λmax sup‖ḋ‖ / c (input-to-state stability).

    From d‖e‖/dt ≤ −(c/λmax)‖e‖ + ‖ḋ‖; the bound is checked once the initial error
    has decayed below 1 % of it (5 slow time constants).
    """
    robot = robots[name]
    amplitude = constant_torque(robot, np.random.default_rng(5))
    omega = 2 * math.pi * 2.0
    gain = gain_for(robot)

    def external(t: float) -> np.ndarray:
        torque: np.ndarray = amplitude * np.sin(omega * t + np.arange(robot.nv))
        return torque

    t, e, D, _, _ = continuous_observer_run(robot, gain, external, duration=0.8)
    lam_max = max(np.linalg.eigvalsh(Dk)[-1] for Dk in D)
    bound = lam_max * omega * np.linalg.norm(amplitude) / gain
    settled = t > 5 * lam_max / gain
    assert settled.any()
    norms = np.linalg.norm(e, axis=1)
    assert norms[settled].max() <= bound
    assert norms[settled].max() > 0.05 * bound  # the bound is not vacuous: the error really is of its order


# --------------------------------------------- 2. discrete time, closed loop
@pytest.fixture(scope="module")
def closed_loop_logs(robots):
    """Each robot simulated for 1.2 s under computed-torque tracking with a constant external torque."""
    logs = {}
    for name, robot in robots.items():
        rng = np.random.default_rng(17)
        q0 = robot.random_configuration(rng)
        d = constant_torque(robot, rng)
        log = nldob.simulate(robot, controller(robot, q0), held(d), q0, np.zeros(robot.nv), DURATION, DT)
        logs[name] = (log, d, residuals(robot, log), eigenvalue_range(robot, log))
    return logs


#: Each discretization's contraction a(α/λ) of the error along an eigenvector of D (e_k = A e_{k−1}, d constant).
CONTRACTION = {
    "backward_euler": lambda ratio: 1.0 / (1.0 + ratio),
    "exact": lambda ratio: np.exp(-ratio),
    "euler": lambda ratio: 1.0 - ratio,
}


@pytest.mark.slow
@pytest.mark.parametrize("discretization", ["backward_euler", "exact", "euler"])
@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"])
def test_measured_decay_of_v_per_step_lies_within_the_contraction_bounds(
    robots, closed_loop_logs, name, discretization
):
    """The library observer's −ΔV/V per step lies between the bounds its discretization's contraction gives.

    With D frozen over step k (at its midpoint; at sample k−1 for forward Euler), the
    error e = d − d̂ obeys e_k = A_k e_{k−1} + (I − A_k) w_k, where w_k = d − d̄_k is the
    one-step residual error (computed here from the log, densely) and A_k is symmetric
    with eigenvalues a(α/λ_i) for the eigenvalues λ_i of D. So with a_lo, a_hi the
    smallest and largest |a| and b the largest |1 − a| at that step,

        a_lo ‖e_{k−1}‖ − f_k ≤ ‖e_k‖ ≤ a_hi ‖e_{k−1}‖ + f_k,   f_k = b ‖w_k‖ + 2 r,

    where r = 1e-12 (‖d‖ + max ‖τ‖) bounds the float64 error of e itself, and the
    measured −ΔV/V = 1 − ‖e_k‖²/‖e_{k−1}‖² lies in the matching interval. This is checked
    on every step where ‖e_{k−1}‖ > 2 f_k, and more than 50 steps must have ‖e_{k−1}‖ > 20 f_k
    (the rate is then bounded to within 10 % of 1 − a²; on the slider, with one eigenvalue,
    that pins the rate itself). Forward Euler runs at α/λ_min ≤ 1 over the log (stable).
    """
    robot = robots[name]
    log, d, d_bar, (lam_min, _) = closed_loop_logs[name]
    gain = gain_for(robot)
    if discretization == "euler":
        gain = min(gain, lam_min / DT)
        d_bar = residuals(robot, log, at_midpoint=False)
    estimate = nldob.NonlinearDisturbanceObserver(robot, DT, gain=gain, discretization=discretization).estimate(
        log.q, log.v, log.tau
    )
    e = np.linalg.norm(d - estimate, axis=1)
    w = np.linalg.norm(d - d_bar, axis=1)
    rounding = 1e-12 * (np.linalg.norm(d) + np.linalg.norm(log.tau, axis=1).max())  # of e, computed in float64
    where = midpoints(robot, log)[0] if discretization != "euler" else np.vstack([log.q[:1], log.q[:-1]])
    checked = 0
    for k in range(1, len(e)):
        a = CONTRACTION[discretization](gain * DT / np.linalg.eigvalsh(robot.inertia(where[k])))
        floor = float(np.abs(1.0 - a).max()) * w[k] + 2 * rounding
        if e[k - 1] <= 2 * floor:  # the error is down to the residual floor: the bound says little
            continue
        slack = floor / e[k - 1]
        rate = 1.0 - (e[k] / e[k - 1]) ** 2
        lowest, highest = 1.0 - (np.abs(a).max() + slack) ** 2, 1.0 - max(0.0, np.abs(a).min() - slack) ** 2
        assert lowest <= rate <= highest, (k, lowest, rate, highest)
        checked += slack < 0.05
    assert checked > 50  # the transient is long enough for the check to mean something


@pytest.mark.slow
@pytest.mark.parametrize("discretization", ["backward_euler", "exact"])
@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"])
def test_discrete_ndob_error_under_envelope(robots, closed_loop_logs, name, discretization):
    """‖e_k‖ ≤ a^k ‖e_0‖ + b/(1−a) sup‖w‖, and V_k ≤ V_{k−1} whenever ‖e_{k−1}‖ exceeds the floor.

    a, b come from the eigenvalue range of D along the simulated trajectory and
    w_k = d − d̄_k from its samples (see the module docstring); for the exact
    step a^k = exp(−c t_k/λmax), the continuous-time envelope itself.
    """
    robot = robots[name]
    log, d, d_bar, (lam_min, lam_max) = closed_loop_logs[name]
    gain = gain_for(robot)
    alpha = gain * DT
    estimate = nldob.NonlinearDisturbanceObserver(robot, DT, gain=gain, discretization=discretization).estimate(
        log.q, log.v, log.tau
    )
    e = np.linalg.norm(d - estimate, axis=1)
    if discretization == "exact":
        a, b = math.exp(-alpha / lam_max), 1 - math.exp(-alpha / lam_min)
    else:
        a, b = lam_max / (lam_max + alpha), alpha / (lam_min + alpha)
    floor = b / (1 - a) * np.linalg.norm(d - d_bar[1:], axis=1).max()
    k = np.arange(len(e))
    envelope = a**k * e[0] + floor
    assert (e <= envelope * (1 + 1e-9)).all()
    if discretization == "exact":
        assert (e <= e[0] * np.exp(-gain * log.t / lam_max) + floor).all()
    above = e[:-1] > floor
    assert (e[1:][above] <= e[:-1][above] * (1 + 1e-12)).all()
    assert e[-1] < 0.05 * e[0]  # it converged, to the residual floor


@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"])
def test_discrete_momentum_observer_error_under_envelope(robots, closed_loop_logs, name):
    """Per joint |e_k| ≤ (1−g)^k |e_0| + sup|w|, g = 1 − exp(−K dt): the uniform low-pass of the residual.

    w_k = d − d̄_k uses the trapezoidal momentum residual, computed here from
    D(q) v and the Coriolis matrix; (1−g)^k = exp(−K t) is the continuous envelope.
    """
    robot = robots[name]
    log, d, _, _ = closed_loop_logs[name]
    K = 2 * math.pi * 3.0
    estimate = nldob.MomentumObserver(robot, DT, gain=K).estimate(log.q, log.v, log.tau)
    p = np.array([robot.inertia(q) @ v for q, v in zip(log.q, log.v)])
    beta = np.array(
        [robot.coriolis_matrix(q, v).T @ v - robot.gravity(q) - robot.friction(v) for q, v in zip(log.q, log.v)]
    )
    w = d - ((p[1:] - p[:-1]) / DT - log.tau[:-1] - 0.5 * (beta[1:] + beta[:-1]))
    e = np.abs(d - estimate)
    envelope = np.exp(-K * log.t)[:, None] * e[0] + np.abs(w).max(axis=0)
    assert (e <= envelope * (1 + 1e-9)).all()
    assert (e[-1] < 0.05 * e[0] + np.abs(w).max(axis=0)).all()


# ------------------------------------------------- 3. the discretizations
def test_forward_euler_bound_is_sharp_on_the_slider(robots):
    """On the slider (λ = m) forward Euler converges at c·dt/m = 1.9 and diverges at 2.1; the library raises past 2."""
    slider = robots["slider"]
    m = slider.inertia([0.0])[0, 0]
    n = 300
    Q, V = np.zeros((n, 1)), np.full((n, 1), 0.1)
    TAU = np.full((n, 1), slider.friction([0.1])[0] - 1.0)  # constant velocity: d = +1 N exactly
    stable = nldob.NonlinearDisturbanceObserver(slider, DT, gain=1.9 * m / DT, discretization="euler").estimate(
        Q, V, TAU
    )
    assert abs(stable[-1, 0] - 1.0) < 1e-6
    with pytest.raises(StabilityError, match="forward Euler is unstable"):
        nldob.NonlinearDisturbanceObserver(slider, DT, gain=2.1 * m / DT, discretization="euler")
    with pytest.warns(StabilityWarning):
        observer = nldob.NonlinearDisturbanceObserver(
            slider, DT, gain=2.1 * m / DT, discretization="euler", on_unstable="warn"
        )
        diverged = observer.estimate(Q, V, TAU)
    assert abs(diverged[-1, 0] - 1.0) > 1e6  # |1 − 2.1|^300 ≈ 2.6e12


def test_forward_euler_violation_is_detected_on_a_multi_dof_robot(robots):
    """On the UR5, c just above 2 λmin(D)/dt at the neutral configuration raises; the message gives the bound."""
    ur5 = robots["ur5"]
    lam_min = np.linalg.eigvalsh(ur5.inertia(ur5.neutral()))[0]
    nldob.NonlinearDisturbanceObserver(ur5, DT, gain=1.9 * lam_min / DT, discretization="euler")
    with pytest.raises(StabilityError, match=f"keep gain below {2 * lam_min / DT:.4g}"):
        nldob.NonlinearDisturbanceObserver(ur5, DT, gain=2.1 * lam_min / DT, discretization="euler")


@pytest.mark.parametrize("discretization", ["backward_euler", "exact"])
@pytest.mark.parametrize("name", ["ur5", "panda", "solo12_floating"])
def test_default_is_stable_100x_past_the_euler_bound(robots, closed_loop_logs, name, discretization):
    """At 100x the forward-Euler gain limit the stable steps stay under the discrete envelope and converge.

    The envelope is the module docstring's a^k ‖e_0‖ + b/(1−a) sup‖w‖; by the end of the
    1.2 s run the transient a^k ‖e_0‖ is below 1 % of ‖e_0‖ on every robot (on the Solo-12 the
    heavy base directions decay at c/λmax ≈ 7.5 /s at this gain).
    """
    robot = robots[name]
    log, d, d_bar, (lam_min, lam_max) = closed_loop_logs[name]
    gain = 100 * 2 * lam_min / DT
    alpha = gain * DT
    estimate = nldob.NonlinearDisturbanceObserver(robot, DT, gain=gain, discretization=discretization).estimate(
        log.q, log.v, log.tau
    )
    assert np.isfinite(estimate).all()
    if discretization == "exact":
        a, b = math.exp(-alpha / lam_max), 1 - math.exp(-alpha / lam_min)
    else:
        a, b = lam_max / (lam_max + alpha), alpha / (lam_min + alpha)
    floor = b / (1 - a) * np.linalg.norm(d - d_bar[1:], axis=1).max()
    e = np.linalg.norm(estimate - d, axis=1)
    assert (e <= (a ** np.arange(len(e)) * e[0] + floor) * (1 + 1e-9)).all()
    assert a ** len(e) < 0.01
    assert e[-1] <= 0.01 * e[0] + floor


@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous", "solo12_floating"])
def test_very_high_gain_tends_to_the_finite_difference_residual(robots, closed_loop_logs, name):
    """As c dt/λ → ∞, d̂_k → d̄_k: ‖d̂_k − d̄_k‖ ≤ λmax/(λmax + α) ‖d̂_{k−1} − d̄_k‖ (backward Euler contraction)."""
    robot = robots[name]
    log, _, d_bar, (_, lam_max) = closed_loop_logs[name]
    gain = 1e4 * lam_max / DT
    estimate = nldob.NonlinearDisturbanceObserver(robot, DT, gain=gain).estimate(log.q, log.v, log.tau)
    contraction = lam_max / (lam_max + gain * DT)
    gap = np.linalg.norm(estimate[1:] - d_bar[1:], axis=1)
    previous_gap = np.linalg.norm(estimate[:-1] - d_bar[1:], axis=1)
    assert (gap <= contraction * previous_gap * (1 + 1e-6) + 1e-9 * np.abs(d_bar).max()).all()


# --------------------------------------------------------- 4. the slider
@pytest.mark.slow
@pytest.mark.parametrize("frequency_hz", [2.0, 10.0, 30.0])
@pytest.mark.parametrize("discretization", ["backward_euler", "exact"])
def test_slider_estimate_is_first_order_low_pass_of_the_force(robots, frequency_hz, discretization):
    """On the 1-DOF slider the estimate of F sin(ωt) has gain 1/√(1+(ωm/c)²) and phase −atan(ωm/c).

    The slider is kept sliding at 0.2 m/s so Coulomb friction keeps its sign.
    The cut-off is c/m for the exact step and ln(1 + c dt/m)/dt for backward
    Euler (its pole 1/(1 + c dt/m) = exp(−ω_eff dt); 9 % lower at c dt/m = 0.2).
    The residual is the mean of d over each step, so no half-sample delay
    appears; what remains is O((ω dt)²) ≤ 0.04 at 30 Hz, in gain (relative)
    and in phase (rad), allowed as 1 % and 0.01 rad (measured: ≤ 0.5 %, 0.005 rad).
    """
    slider = robots["slider"]
    m = slider.inertia([0.0])[0, 0]
    cutoff = 200.0  # rad/s, the haptic-simulation note's example
    gain = cutoff * m
    omega = 2 * math.pi * frequency_hz

    def hold_speed(t, q, v):
        return slider.friction(np.array([0.2])) + 50.0 * (0.2 - v)

    log = nldob.simulate(slider, hold_speed, lambda t: np.array([math.sin(omega * t)]), [0.0], [0.2], 1.5, DT)
    assert (log.v > 0).all()
    estimate = nldob.NonlinearDisturbanceObserver(slider, DT, gain=gain, discretization=discretization).estimate(
        log.q, log.v, log.tau
    )
    settled = log.t > 0.5
    t = log.t[settled]
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    (s, c), *_ = np.linalg.lstsq(basis, estimate[settled, 0], rcond=None)
    measured_gain, measured_phase = math.hypot(s, c), math.atan2(c, s)
    effective = cutoff if discretization == "exact" else math.log1p(cutoff * DT) / DT
    expected_gain = 1 / math.sqrt(1 + (omega / effective) ** 2)
    expected_phase = -math.atan(omega / effective)
    assert measured_gain == pytest.approx(expected_gain, rel=0.01)
    assert measured_phase == pytest.approx(expected_phase, abs=0.01)


def test_no_warning_from_stable_discretizations(robots, closed_loop_logs):
    """The stable steps never warn, even at gains where forward Euler would be wildly unstable."""
    log, *_ = closed_loop_logs["panda"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        nldob.NonlinearDisturbanceObserver(robots["panda"], DT, gain=1e6).estimate(log.q, log.v, log.tau)
