r"""The super-twisting momentum observer: finite-time convergence, bounded error, its chattering bound.

The reference for convergence is Moreno & Osorio's (2012) quadratic Lyapunov function
:math:`V = \zeta^\top P \zeta`, :math:`\zeta = (|e|^{1/2}\operatorname{sgn} e,\ d - \sigma)`:
for constant :math:`d`, :math:`\dot\zeta = A\zeta/|\zeta_1|` with
:math:`A = \begin{pmatrix}-k_1/2 & 1/2\\ -k_2 & 0\end{pmatrix}`, and with
:math:`A^\top P + PA = -I` (scipy), :math:`\dot V \le -\gamma V^{1/2}`,
:math:`\gamma = \lambda_{\min}(P)^{1/2}/\lambda_{\max}(P)`, so :math:`e = 0`, :math:`\sigma = d`
after at most :math:`T = 2 V(0)^{1/2}/\gamma`. The tests compute :math:`T` from the gains, not from
the observer, in the coordinates :math:`(e, z)/k_2` where the gains are :math:`(k_1/\sqrt{k_2}, 1)`:
the super-twisting dynamics are invariant under :math:`(e, z, k_1, k_2) \to (e, z, k_1\sqrt\lambda, k_2\lambda)/\lambda`
at the same time scale, and the bound with :math:`Q = I` is far less conservative there (about 6x the measured time).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _family import DT, SCALE, assert_estimate_is_updates, robot, ur5_log
from conftest import ROBOTS
from scipy.linalg import solve_continuous_lyapunov

import nldob
from nldob.apps import bench
from nldob.exceptions import InvalidParameterError
from nldob.observers.sliding_mode import super_twisting_gains, super_twisting_step


def reaching_time_bound(k1: float, k2: float, z0: float) -> float:
    """Moreno & Osorio's bound 2 V(0)^(1/2) / gamma on the convergence time from e = 0, d - sigma = z0."""
    k1, z0 = k1 / math.sqrt(k2), z0 / k2  # the scaled coordinates, k2 -> 1 (module docstring)
    A = np.array([[-k1 / 2.0, 0.5], [-1.0, 0.0]])
    P = solve_continuous_lyapunov(A.T, -np.eye(2))
    eigenvalues = np.linalg.eigvalsh(P)
    gamma = math.sqrt(eigenvalues[0]) / eigenvalues[-1]
    zeta = np.array([0.0, z0])
    return 2.0 * math.sqrt(float(zeta @ P @ zeta)) / float(gamma)


@pytest.mark.parametrize("key", list(ROBOTS))
def test_estimate_rows_are_updates_bit_for_bit(key):
    """Row k of estimate is the k-th update, bit for bit, and the state left is the same (next update agrees)."""
    model = robot(key)
    Q, V, TAU = bench.sample_log(model, 41, seed=12, dt=DT)
    assert_estimate_is_updates(nldob.SlidingModeObserver(model, DT, rate_bound=500.0), Q, V, TAU)


def test_finite_time_convergence_on_a_constant_force():
    """A constant push on the UR5: each sigma reaches d (to 1e-4) within the Lyapunov bound T, and stays.

    T is the continuous-time bound, plus 5 steps for the discretization; sigma never moves more than k2 dt
    per step (the chattering bound), so it cannot arrive before |d| / k2.
    """
    d = 2.0 * SCALE
    log = ur5_log(lambda t: d, duration=0.6)
    k1, k2 = super_twisting_gains(200.0)
    sigma = nldob.SlidingModeObserver(nldob.load_robot("ur5"), DT, k1=k1, k2=k2).estimate(log.q, log.v, log.tau)
    for j in range(6):
        late = np.flatnonzero(np.abs(sigma[:, j] - d[j]) > 1e-4 * d[j])
        reached = (late[-1] + 1) * DT if len(late) else 0.0
        assert reached <= reaching_time_bound(k1, k2, d[j]) + 5 * DT
        assert reached >= d[j] / k2 - DT  # it cannot be faster than its slew-rate limit
    assert np.abs(np.diff(sigma, axis=0)).max() <= k2 * DT * (1 + 1e-12)


def test_bounded_error_on_a_sine():
    """For d = A sin(w t) with the gains for L = max |A w|: |sigma - d| <= |A w| dt / 2 (+1 %) at every sample.

    The observer starts in the sliding set (e = 0, sigma = d = 0) and stays there since |d'| <= L < k2.
    There the implicit step gives sigma_k = d_bar_k, the mean of d over the step: half a step behind
    d(t_k), hence |d_bar_k - d(t_k)| <= |A w| dt / 2 to first order.
    """
    amplitude, omega = 2.0 * SCALE, 2 * math.pi * 2.0
    log = ur5_log(lambda t: amplitude * np.sin(omega * t), duration=1.0)
    rates = amplitude * omega
    k1, k2 = super_twisting_gains(float(rates.max()))
    sigma = nldob.SlidingModeObserver(nldob.load_robot("ur5"), DT, k1=k1, k2=k2).estimate(log.q, log.v, log.tau)
    error = np.abs(sigma - log.d)
    assert np.all(error.max(axis=0) <= 1.01 * rates * DT / 2.0)


@pytest.mark.slow
@pytest.mark.parametrize("dt", [1e-4, 1e-2, 1.0])
def test_implicit_step_converges_in_finite_steps_at_every_step_length(dt):
    """The kernel alone on a constant residual: sigma reaches it exactly (e = 0) and stays, at every dt.

    Explicit Euler would oscillate by k2 dt or diverge at large k dt; the implicit step cannot overshoot.
    """
    k1, k2 = np.array([1.5]), np.array([1.1])
    error, sigma = np.zeros(1), np.zeros(1)
    steps = math.ceil(3.0 * reaching_time_bound(1.5, 1.1, 1.0) / dt) + 2
    history = []
    for _ in range(steps):
        error, sigma = super_twisting_step(error, sigma, np.ones(1), dt, k1, k2)
        history.append(sigma[0])
    assert sigma[0] == pytest.approx(1.0, abs=1e-12)
    assert error[0] == 0.0
    assert max(np.abs(np.diff(history)).max(initial=0.0), abs(history[0])) <= k2[0] * dt * (1 + 1e-12)


def test_gain_rule_and_parameters():
    """super_twisting_gains is 1.5 sqrt(L), 1.1 L; non-positive gains and bounds raise InvalidParameterError."""
    assert super_twisting_gains(100.0) == pytest.approx((15.0, 110.0))
    with pytest.raises(InvalidParameterError, match="rate_bound"):
        super_twisting_gains(0.0)
    with pytest.raises(InvalidParameterError, match="k2"):
        nldob.SlidingModeObserver(robot("ur5"), DT, k1=1.0, k2=-1.0)
