r"""The higher-order momentum observer: its transfer function, its ramp tracking, its discretization.

References independent of the observer: the closed-form step response of
:math:`H(s) = 1 - (s/(s+\omega))^n` (a Laguerre polynomial), scipy's ``lsim`` of
:math:`H` on the true disturbance, and the first-order momentum observer.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _backends import BACKENDS
from _family import DT, SCALE, assert_estimate_is_updates, ramp_log, robot, ur5_log
from conftest import ROBOTS
from scipy import signal
from scipy.linalg import expm

import nldob
from nldob.apps import bench
from nldob.exceptions import InvalidParameterError
from nldob.observers.higher_order import zero_order_hold


def _log(key: str, samples: int = 40):
    return bench.sample_log(robot(key), samples, seed=11, dt=DT)


def _step_response(order: int, x: np.ndarray) -> np.ndarray:
    """Unit-step response of H at omega t = x: 1 - e^-x L_{n-1}(x), L the Laguerre polynomial."""
    laguerre = sum(math.comb(order - 1, j) * (-x) ** j / math.factorial(j) for j in range(order))
    response: np.ndarray = 1.0 - np.exp(-x) * laguerre
    return response


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("key", list(ROBOTS))
def test_order_one_is_the_momentum_observer_bit_for_bit(key, backend):
    """order=1 at bandwidth f equals MomentumObserver(K = 2 pi f, exact) bit for bit, by estimate and by update.

    On either backend, both observers on the same one (compiled: both run the momentum kernel; the
    backends differ from each other in the last bits: ``tests/test_kernels_momentum.py``).
    """
    model = robot(key)
    Q, V, TAU = _log(key)
    higher = nldob.HigherOrderDisturbanceObserver(model, DT, bandwidth_hz=7.0, order=1, backend=backend)
    first = nldob.MomentumObserver(model, gain=2 * math.pi * 7.0, dt=DT, backend=backend)
    np.testing.assert_array_equal(higher.estimate(Q, V, TAU), first.estimate(Q, V, TAU))
    higher.reset()
    first.reset()
    for q, v, tau in zip(Q, V, TAU, strict=True):
        np.testing.assert_array_equal(higher.update(q, v, tau), first.update(q, v, tau))


@pytest.mark.parametrize("key", list(ROBOTS))
@pytest.mark.parametrize("order", [2, 3])
def test_estimate_rows_are_updates_bit_for_bit(key, order):
    """Row k of estimate is the k-th update, bit for bit, and the state left is the same (next update agrees)."""
    model = robot(key)
    Q, V, TAU = _log(key, 41)
    assert_estimate_is_updates(
        nldob.HigherOrderDisturbanceObserver(model, DT, bandwidth_hz=4.0, order=order), Q, V, TAU
    )


@pytest.mark.parametrize("h", [0.01, 1.0, 100.0])
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_zero_order_hold_is_exact_and_stable(order, h):
    """At omega dt = 0.01, 1, 100 the step is exact (the closed-form step response, 1e-12), stable and consistent.

    A held unit input gives H's step response at every sample; Phi's powers decay; at large
    omega dt the output is the input.

    The spectral radius is checked through ||Phi^k|| (eigenvalues of a Jordan block are ill-conditioned).
    """
    phi, gamma, c = zero_order_hold(order, h)
    x = np.zeros(order)
    steps = math.ceil(40.0 / h)  # omega t = 40: the decay e^-40 (40)^(n-1) is below 1e-12
    outputs = []
    for _ in range(steps):
        x = phi @ x + gamma
        outputs.append(c @ x)
    expected = _step_response(order, h * np.arange(1, steps + 1))
    np.testing.assert_allclose(outputs, expected, rtol=0, atol=1e-12)
    power = np.linalg.matrix_power(phi, steps)
    assert np.abs(power).max() < 1e-9
    if h == 100.0:
        assert abs(outputs[0] - 1.0) < 1e-12  # consistent: d_hat_k = d_bar_k as omega dt -> infinity


@pytest.mark.parametrize("order", range(1, 7))
def test_zero_order_hold_equals_scipy_expm(order):
    """The finite-sum exponential equals scipy.linalg.expm of the augmented companion matrix, 1e-13.

    Phi absolutely, Gamma relative to its size (it is ~h^n/n! for small h): h from 1e-6 to 1e4 covers
    both branches of the incomplete gamma function (series below h = 30, direct above).
    """
    a = np.array([math.comb(order, i) for i in range(order)], dtype=float)
    augmented = np.zeros((order + 1, order + 1))
    augmented[: order - 1, 1:order] = np.eye(order - 1)
    augmented[order - 1, :order] = -a
    augmented[order - 1, order] = 1.0
    for h in (1e-6, 1e-3, 0.1, 1.0, 10.0, 29.9, 30.1, 100.0, 1e4):
        exponential = expm(augmented * h)
        phi, gamma, c = zero_order_hold(order, h)
        np.testing.assert_allclose(phi, exponential[:order, :order], rtol=0, atol=1e-13)
        reference = exponential[:order, order]
        np.testing.assert_allclose(gamma, reference, rtol=0, atol=1e-13 * np.abs(reference).max())
        np.testing.assert_array_equal(c, a)


def test_zero_order_hold_of_order_one_is_the_exponential_filter():
    """For order 1, Phi = e^-h and Gamma = 1 - e^-h (the momentum observer's exact gain), to rounding."""
    for h in (1e-3, 0.5, 50.0):
        phi, gamma, c = zero_order_hold(1, h)
        assert phi[0, 0] == pytest.approx(math.exp(-h), rel=1e-14, abs=1e-300)
        assert gamma[0] * c[0] == pytest.approx(-math.expm1(-h), rel=1e-14)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_ramp_steady_state_error(order):
    """A ramp of slope a: order 1 lags by a/omega, order >= 2 tracks it with a steady error below a dt / 10.

    The residual error is the discretization's, not a lag (a/omega = 32 a dt here).

    At t = 0.8 s after the ramp's start, omega t = 25: the transient (omega t)^(n-1) e^(-omega t) is < 1e-8.
    """
    log = ramp_log()
    slope = 10.0 * SCALE / 4.0
    omega = 2 * math.pi * 5.0
    obs = nldob.HigherOrderDisturbanceObserver(nldob.load_robot("ur5"), DT, bandwidth_hz=5.0, order=order)
    error = log.d[-1] - obs.estimate(log.q, log.v, log.tau)[-1]
    if order == 1:
        np.testing.assert_allclose(error, slope / omega, rtol=1e-3)
    else:
        assert np.all(np.abs(error) < slope * DT / 10.0), error / (slope * DT)


@pytest.mark.slow
@pytest.mark.parametrize("order", [2, 3])
def test_matches_the_continuous_transfer_function(order):
    """On a UR5 pushed by a ramp plus a 3 Hz sine, the estimate follows lsim of H(s) on the true d.

    The ideal is evaluated on a 0.1 ms grid. Tolerance 5e-4 of the disturbance's range: the step residual is
    the mean of d over the step, off by dt^2 |d''| / 12 ~ 3e-5 of the range here (measured: 6e-5 to 9e-5).
    """
    omega = 2 * math.pi * 8.0

    def external(t: float) -> np.ndarray:
        torque: np.ndarray = SCALE * (2.0 * t + math.sin(2 * math.pi * 3.0 * t))
        return torque

    log = ur5_log(external)
    fine = np.linspace(0.0, log.t[-1], 10 * (len(log.t) - 1) + 1)
    numerator = np.polysub(np.poly1d([1.0, omega]) ** order, np.poly1d([1.0] + [0.0] * order)).coeffs
    system = signal.lti(numerator, (np.poly1d([1.0, omega]) ** order).coeffs)
    ideal = np.array([signal.lsim(system, [external(t)[j] for t in fine], fine)[1][::10] for j in range(6)]).T
    estimate = nldob.HigherOrderDisturbanceObserver(
        nldob.load_robot("ur5"), DT, bandwidth_hz=8.0, order=order
    ).estimate(log.q, log.v, log.tau)
    span = np.ptp(log.d, axis=0)
    assert np.all(np.abs(estimate - ideal).max(axis=0) < 5e-4 * span)


def test_parameters_are_checked():
    """Bad bandwidth and order raise InvalidParameterError before anything runs."""
    ur5 = robot("ur5")
    with pytest.raises(InvalidParameterError, match="bandwidth"):
        nldob.HigherOrderDisturbanceObserver(ur5, DT, bandwidth_hz=0.0)
    for order in (0, 2.0, 7):  # 2.0: a float is refused
        with pytest.raises(InvalidParameterError, match="order"):
            nldob.HigherOrderDisturbanceObserver(ur5, DT, bandwidth_hz=5.0, order=order)  # type: ignore[arg-type]


def test_initial_estimate_is_a_steady_state():
    """reset(d0) on a log with no disturbance: the estimate starts at d0 and falls as d0 (1 - H's step response).

    Tolerance 1e-3 of the scale: the simulated residual of a disturbance-free log is not exactly zero.
    """
    ur5 = nldob.load_robot("ur5")
    log = ur5_log(lambda t: np.zeros(6), duration=0.3)
    obs = nldob.HigherOrderDisturbanceObserver(ur5, DT, bandwidth_hz=5.0, order=3)
    obs.reset(d0=SCALE)
    out = np.array([obs.update(q, v, tau) for q, v, tau in zip(log.q, log.v, log.tau, strict=True)])
    np.testing.assert_array_equal(out[0], SCALE)
    expected = SCALE * (1.0 - _step_response(3, 2 * math.pi * 5.0 * log.t))[:, np.newaxis]
    assert np.all(np.abs(out - expected) < 1e-3 * SCALE)


@pytest.mark.parametrize("key", ["ur5", "solo12_floating"])
def test_very_high_bandwidth_gives_the_dense_momentum_residual(key):
    """At omega dt = 100 the estimate of every step is the momentum residual, computed here with dense terms.

    The reference: p = D v (crba), beta = C^T v - G - F (computeCoriolisMatrix, gravity, friction),
    d_bar_k = (p_k - p_{k-1})/dt - tau_{k-1} - (beta_{k-1} + beta_k)/2. The filter's memory is e^-100 of
    the previous step (< 1e-40), so the tolerance is the dense terms' rounding, 1e-9 of the scale.
    """
    model = robot(key)
    Q, V, TAU = _log(key)
    data = model.model.createData()

    def terms(q, v):
        D = pin.crba(model.model, data, q)
        D = np.triu(D) + np.triu(D, 1).T
        C = np.array(pin.computeCoriolisMatrix(model.model, data, q, v))
        G = np.array(pin.computeGeneralizedGravity(model.model, data, q))
        return D @ v, C.T @ v - G - (model.viscous * v + model.coulomb * np.sign(v))

    p, beta = zip(*(terms(q, v) for q, v in zip(Q, V, strict=True)), strict=True)
    residuals = np.array(
        [(p[k] - p[k - 1]) / DT - TAU[k - 1] - 0.5 * (beta[k - 1] + beta[k]) for k in range(1, len(Q))]
    )
    bandwidth = 100.0 / (2 * math.pi * DT)
    estimate = nldob.HigherOrderDisturbanceObserver(model, DT, bandwidth_hz=bandwidth, order=3).estimate(Q, V, TAU)
    scale = np.abs(residuals).max()
    np.testing.assert_allclose(estimate[1:], residuals, rtol=0, atol=1e-9 * scale)
