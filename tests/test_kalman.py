"""The Kalman momentum observer: consistent covariance, and at least as good as any tuned momentum observer.

The logs are drawn from the model the filter assumes, built without the library's
momentum terms: a smooth joint path (q, v), p = D v and beta = C^T v - G - F from
``RobotModel``'s public dynamics, the disturbance an exactly sampled random walk
(its value and its integral over each step jointly Gaussian), and the applied
torque chosen so that the momentum balance p_k - p_{k-1} = dt (tau + beta_bar) + int d
holds; then the logged torque and velocity get their white noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _family import DT, assert_estimate_is_updates, robot
from conftest import ROBOTS
from scipy.stats import chi2

import nldob
from nldob.apps import bench
from nldob.exceptions import DimensionError, InvalidParameterError

RATE, VELOCITY_NOISE, TORQUE_NOISE, PRIOR = 20.0, 2e-3, 0.05, 5.0


def model_log(model: nldob.RobotModel, samples: int, rng: np.random.Generator):
    """(Q, V measured, TAU logged, D true) drawn from the filter's own model (module docstring)."""
    nv = model.nv
    t = DT * np.arange(samples)
    phase, frequency = rng.uniform(0, 2 * math.pi, nv), rng.uniform(0.2, 0.6, nv)
    start = model.neutral() + rng.uniform(-0.5, 0.5, nv)
    Q = start + 0.3 * np.sin(2 * math.pi * frequency * t[:, None] + phase)
    V = 0.3 * 2 * math.pi * frequency * np.cos(2 * math.pi * frequency * t[:, None] + phase)
    p = np.array([model.inertia(q) @ v for q, v in zip(Q, V, strict=True)])
    beta = np.array(
        [model.coriolis_matrix(q, v).T @ v - model.gravity(q) - model.friction(v) for q, v in zip(Q, V, strict=True)]
    )
    step = RATE**2 * np.array([[DT**3 / 3, DT**2 / 2], [DT**2 / 2, DT]])
    root = np.linalg.cholesky(step)
    d = np.empty((samples, nv))
    d[0] = PRIOR * rng.normal(size=nv)
    tau = np.empty((samples, nv))
    for k in range(1, samples):
        integral, change = root @ rng.normal(size=(2, nv))
        d[k] = d[k - 1] + change
        tau[k - 1] = (p[k] - p[k - 1] - (DT * d[k - 1] + integral)) / DT - 0.5 * (beta[k - 1] + beta[k])
    tau[-1] = tau[-2]
    measured_v = V + VELOCITY_NOISE * rng.normal(size=V.shape)
    logged_tau = tau + TORQUE_NOISE * rng.normal(size=tau.shape)
    return Q, measured_v, logged_tau, d


def _filter(model: nldob.RobotModel) -> nldob.KalmanDisturbanceObserver:
    return nldob.KalmanDisturbanceObserver(
        model, DT, torque_noise=TORQUE_NOISE, velocity_noise=VELOCITY_NOISE, disturbance_rate=RATE, initial_std=PRIOR
    )


@pytest.mark.parametrize("key", list(ROBOTS))
def test_estimate_rows_are_updates_bit_for_bit(key):
    """Row k of estimate is the k-th update, bit for bit, and the covariance and state left are the same."""
    model = robot(key)
    Q, V, TAU = bench.sample_log(model, 41, seed=13, dt=DT)
    obs = nldob.KalmanDisturbanceObserver(model, DT, torque_noise=0.1, velocity_noise=1e-3, disturbance_rate=50.0)
    obs.estimate(Q, V, TAU)
    covariance = obs.covariance
    assert_estimate_is_updates(obs, Q, V, TAU)
    np.testing.assert_array_equal(covariance, obs.covariance)


def _nees_totals(model: nldob.RobotModel, rate: float, runs: int, checked: tuple[int, ...]) -> np.ndarray:
    """The NEES summed over independent model runs at each checked sample, for a filter told ``rate``."""
    rng = np.random.default_rng(20261215)
    totals = np.zeros(len(checked))
    for _ in range(runs):
        Q, V, TAU, d = model_log(model, checked[-1] + 1, rng)
        obs = nldob.KalmanDisturbanceObserver(
            model,
            DT,
            torque_noise=TORQUE_NOISE,
            velocity_noise=VELOCITY_NOISE,
            disturbance_rate=rate,
            initial_std=PRIOR,
        )
        for k, (q, v, tau) in enumerate(zip(Q, V, TAU, strict=True)):
            estimate = obs.update(q, v, tau)
            if k in checked:
                error = d[k] - estimate
                totals[checked.index(k)] += error @ np.linalg.solve(obs.covariance, error)
    return totals


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_nees_is_in_its_chi_square_band(name):
    """Over 40 independent runs drawn from the model, the summed NEES at a sample lies in chi2(40 nv)'s 99.9 % band.

    Runs are independent, so the sum of e^T P^-1 e over them at one sample index is chi-square with
    40 nv degrees of freedom if P is the true covariance; checked at samples 1, 30 and 150 (the prior's
    transient and the steady state). The disturbance's prior is the filter's (d_0 ~ N(0, PRIOR^2)). The
    robots keep their URDF friction (none on the UR5, viscous on the Panda): a Coulomb term of the noisy
    velocity would be outside the model. The test has power: told 3x the true rate, the filter falls out.
    """
    model = nldob.load_robot(name)
    runs = 40
    dof = runs * model.nv
    low, high = chi2.ppf(0.0005, dof), chi2.ppf(0.9995, dof)
    totals = _nees_totals(model, RATE, runs, (1, 30, 150))
    assert np.all((low < totals) & (totals < high)), (totals, low, high)
    if name == "ur5":
        assert np.all(_nees_totals(model, 3.0 * RATE, runs, (30, 150)) < low)


@pytest.mark.slow
def test_at_least_as_good_as_the_best_tuned_momentum_observer():
    """With the right noise figures, the filter's RMS error is below the best of 25 momentum-observer gains.

    The filter is the minimum-variance estimator for this model; the momentum observer, at any K, is
    another linear filter of the same data, so it cannot do better in expectation. The first 0.2 s
    (both observers' start-up) are left out.
    """
    model = nldob.load_robot("ur5")
    Q, V, TAU, d = model_log(model, 3000, np.random.default_rng(3))
    skip = 200
    kalman = _filter(model).estimate(Q, V, TAU)
    kalman_rms = float(np.sqrt(np.mean((kalman - d)[skip:] ** 2)))
    momentum_rms = [
        float(np.sqrt(np.mean((nldob.MomentumObserver(model, DT, gain=gain).estimate(Q, V, TAU) - d)[skip:] ** 2)))
        for gain in np.geomspace(5.0, 2000.0, 25)
    ]
    assert kalman_rms <= min(momentum_rms), (kalman_rms, min(momentum_rms))


def test_covariance_is_symmetric_positive_and_settles():
    """The covariance stays symmetric positive definite and converges (steady-state filter) on a long run."""
    model = nldob.load_robot("ur5")
    Q, V, TAU, _ = model_log(model, 600, np.random.default_rng(4))
    obs = _filter(model)
    obs.reset()
    history = []
    for q, v, tau in zip(Q, V, TAU, strict=True):
        obs.update(q, v, tau)
        history.append(obs.covariance)
    for covariance in history[::50]:
        np.testing.assert_array_equal(covariance, covariance.T)
        assert np.linalg.eigvalsh(covariance)[0] > 0.0
    assert np.abs(history[-1] - history[-100]).max() < 0.05 * np.abs(history[-1]).max()


def test_parameters_are_checked():
    """Negative torque noise, non-positive velocity noise or rate raise InvalidParameterError."""
    model = robot("ur5")
    with pytest.raises(InvalidParameterError, match="torque_noise"):
        nldob.KalmanDisturbanceObserver(model, DT, torque_noise=-0.1, velocity_noise=1e-3, disturbance_rate=10.0)
    with pytest.raises(DimensionError, match="torque_noise"):
        nldob.KalmanDisturbanceObserver(model, DT, torque_noise=[0.1, 0.1], velocity_noise=1e-3, disturbance_rate=10.0)
    with pytest.raises(InvalidParameterError, match="velocity_noise"):
        nldob.KalmanDisturbanceObserver(model, DT, torque_noise=0.1, velocity_noise=0.0, disturbance_rate=10.0)
    with pytest.raises(InvalidParameterError, match="disturbance_rate"):
        nldob.KalmanDisturbanceObserver(model, DT, torque_noise=0.1, velocity_noise=1e-3, disturbance_rate=math.inf)
