r"""The observer family against MuJoCo: each observer's discrete estimate against its ideal continuous response.

The MuJoCo scenarios of :mod:`~nldob.apps.validation.crosscheck` are run with their smooth push
and with a *ramp* (:func:`ramp_force`: a force still rising at the end, the case the
higher-order observer is for). The ideal responses are computed on MuJoCo's fine grid
(step :math:`h`, ten per sample) from the truth :math:`d = J^\top f`, not from the samples:

- ``ndob`` and ``momentum``: :func:`~nldob.apps.validation.ideal.nonlinear_response` and
  :func:`~nldob.apps.validation.ideal.momentum_response` (the NDOB's gain for the bandwidth of its
  slowest direction, :func:`~nldob.gain_for_bandwidth`);
- ``higher_order``: :math:`H(s) = 1 - (s/(s+\omega))^n` applied to :math:`d` by ``scipy.signal.lsim``
  (input linear between grid points), an integrator independent of the observer's zero-order hold;
- ``kalman``: the filter's continuous-time limit, the same model stepped at :math:`h` with the
  same noise *intensities* (measurement :math:`\sigma_v^2\Delta t/h` per step, torque
  :math:`\sigma_\tau^2\Delta t/h`), measuring the true momentum: in error form
  :math:`\pi = p - \hat p`, predict :math:`\pi^- = \pi + h(\bar d - \hat d)`, update with the gains of
  :class:`~nldob.observers.kalman.KalmanCovariance` at MuJoCo's inertia;
- ``sliding_mode``: :math:`\sigma = d`. The push starts at 0 = :math:`\sigma(0)` with
  :math:`|\dot d| \le L < k_2` (gains from the run's own :math:`L`), so the continuous
  super-twisting observer never leaves the sliding set.

Errors are the RMS of the error norm over the RMS of the truth norm.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import signal

from nldob.apps.compare import family
from nldob.apps.validation.crosscheck import SCENARIOS, simulate_scenario
from nldob.apps.validation.ideal import momentum_response, nonlinear_response
from nldob.apps.validation.mujoco_sim import ForceLaw, MujocoRun
from nldob.bandwidth import gain_for_bandwidth
from nldob.model import RobotModel
from nldob.observers import Observer
from nldob.observers.kalman import INITIAL_STD, KalmanCovariance, rate_for_bandwidth
from nldob.observers.registry import OBSERVERS
from nldob.typing import Matrix, Vector

#: The scenarios of the family's cross-check by default.
NAMES: tuple[str, ...] = ("ur5", "panda")
#: The observers validated here, the NDOB and the momentum observer on the ramp too.
FAMILY: tuple[str, ...] = tuple(OBSERVERS)
#: The noise figures the Kalman filter is told (the MuJoCo samples are exact; these set its bandwidth).
VELOCITY_NOISE, TORQUE_NOISE = 1e-3, 0.05
#: The ramp: start (s) and time to reach the scenario's peak force (s).
RAMP_START, RAMP_TIME = 0.1, 0.6


def ramp_force(peak: float) -> ForceLaw:
    """A world-frame force (N) rising linearly from RAMP_START, reaching ``peak`` after RAMP_TIME, not stopping."""
    direction = np.array([1.0, -0.5, 0.3], dtype=np.float64)

    def force(t: float) -> Vector:
        return peak * max(t - RAMP_START, 0.0) / RAMP_TIME * direction

    return force


def higher_order_response(d: Matrix, h: float, omega: float, order: int) -> Matrix:
    """H(s) = 1 - (s/(s + omega))^order applied to each column of ``d`` (grid step h) by scipy's lsim."""
    denominator = np.poly1d([1.0, omega]) ** order
    numerator = np.polysub(denominator, np.poly1d([1.0] + [0.0] * order))
    system = signal.lti(numerator.coeffs, denominator.coeffs)
    t = h * np.arange(d.shape[0])
    columns = [np.asarray(signal.lsim(system, d[:, j], t)[1], dtype=np.float64) for j in range(d.shape[1])]
    response: Matrix = np.array(columns).reshape(d.shape[1], -1).T
    return response


def kalman_response(run: MujocoRun, dt: float, rates: Vector) -> Matrix:
    """The Kalman filter's continuous-time limit along the run (module docstring), from zero state."""
    h = float(run.fine_t[1] - run.fine_t[0])
    scale = math.sqrt(dt / h)
    nv = run.fine_d.shape[1]
    covariance = KalmanCovariance(np.full(nv, TORQUE_NOISE * scale), np.full(nv, VELOCITY_NOISE * scale), rates)
    covariance.start(run.fine_inertia[0], INITIAL_STD**2)
    momentum_error, estimate = np.zeros(nv), np.zeros(nv)
    out = np.zeros_like(run.fine_d)
    for j in range(1, run.fine_d.shape[0]):
        predicted = momentum_error + h * (0.5 * (run.fine_d[j - 1] + run.fine_d[j]) - estimate)
        gain_p, gain_d = covariance.gains(run.fine_inertia[j], h)
        momentum_error = predicted - gain_p @ predicted
        estimate = estimate + gain_d @ predicted
        out[j] = estimate
    return out


def family_observers(robot: RobotModel, run: MujocoRun, bandwidth: float, dt: float) -> dict[str, Observer]:
    """The observers at ``bandwidth`` Hz (:func:`nldob.apps.compare.family`; the run's own rate bound), by name."""
    bound = np.abs(np.diff(run.fine_d, axis=0)).max(axis=0) / float(run.fine_t[1] - run.fine_t[0])
    makers = family(robot, bandwidth, dt, run.fine_inertia[0], (VELOCITY_NOISE, TORQUE_NOISE), bound)
    return {name: makers["higher_order 2" if name == "higher_order" else name](robot, dt) for name in FAMILY}


def ideal_responses(robot: RobotModel, run: MujocoRun, bandwidth: float, dt: float) -> dict[str, Matrix]:
    """Each observer's ideal response at the samples (module docstring)."""
    h = float(run.fine_t[1] - run.fine_t[0])
    omega = 2.0 * math.pi * bandwidth
    rates = rate_for_bandwidth(run.fine_inertia[0], bandwidth, VELOCITY_NOISE, TORQUE_NOISE, dt)
    fine = {
        "ndob": nonlinear_response(run.fine_d, run.fine_inertia, h, gain_for_bandwidth(robot, bandwidth, dt).gain),
        "momentum": momentum_response(run.fine_d, h, omega),
        "higher_order": higher_order_response(run.fine_d, h, omega, 2),
        "kalman": kalman_response(run, dt, rates),
        "sliding_mode": run.fine_d,
    }
    return {name: response[:: run.substeps] for name, response in fine.items()}


def _relative(error: Matrix, truth: Matrix) -> float:
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1)) / np.mean(np.sum(truth**2, axis=1))))


def family_crosscheck(duration: float = 1.2, bandwidth: float = 10.0, names: tuple[str, ...] = NAMES) -> dict[str, Any]:
    """Every scenario with its push and with the ramp, every family observer: errors to the truth and the ideal.

    Returns:
        ``{"bandwidth_hz", "duration_s", "runs": [{"scenario", "push", "observer", "vs_truth", "vs_ideal"}]}``.
    """
    runs = []
    for name in names:
        scenario = SCENARIOS[name]
        robot = scenario.load()
        for push, force in (("smooth", None), ("ramp", ramp_force(scenario.force_n))):
            _, run = simulate_scenario(scenario, duration=duration, force=force)
            traj = run.trajectory
            dt = float(traj.t[1] - traj.t[0])
            ideals = ideal_responses(robot, run, bandwidth, dt)
            for observer, obs in family_observers(robot, run, bandwidth, dt).items():
                estimate = obs.estimate(traj.q, traj.v, traj.tau)
                runs.append(
                    {
                        "scenario": name,
                        "push": push,
                        "observer": observer,
                        "vs_truth": _relative(estimate - traj.d, traj.d),
                        "vs_ideal": _relative(estimate - ideals[observer], traj.d),
                    }
                )
    return {"bandwidth_hz": bandwidth, "duration_s": duration, "runs": runs}


def table(result: dict[str, Any]) -> str:
    """The runs as a Markdown table."""
    lines = [
        f"Family at {result['bandwidth_hz']:g} Hz, {result['duration_s']:g} s runs (errors relative to RMS truth).",
        "",
        "| robot | push | observer | vs truth | vs ideal |",
        "|---|---|---|---|---|",
    ]
    for run in result["runs"]:
        lines.append(
            f"| {run['scenario']} | {run['push']} | {run['observer']} | {run['vs_truth']:.2e} | {run['vs_ideal']:.2e} |"
        )
    return "\n".join(lines) + "\n"
