r"""Experiment 1, force estimation (the paper's Figs. 2-3), and the choice of the observer gain.

The arm (van Beek et al.'s hand) moves the handle in free space and against
an open-loop wall;
:class:`nldob.NonlinearDisturbanceObserver` (``load_robot("slider")``,
backward Euler, output limited to ±4 N) runs on the logged encoder position,
backward-difference velocity and the applied commands, aligned as in the
loop (:func:`nldob.apps.paper.controllers.aligned_torque`), and is compared with the
force sensor (RMS, peak, lag by :func:`nldob.metrics.summarize`).

Gain. The estimate's error splits into quantization noise, which grows like
:math:`c\,\sigma_v` (:math:`\sigma_v = \Delta/(T\sqrt6)`), and tracking error,
which shrinks as the cut-off :math:`c/(2\pi m)` rises; the gain minimizing
the total RMS error against the true hand force over both logs is kept: the
best grid point, refined by the vertex of a parabola in :math:`\ln c`
through it and its neighbours.
"""

from __future__ import annotations

import math

import numpy as np

from nldob import metrics
from nldob.apps.paper import loop
from nldob.apps.paper.controllers import OpenLoop, VirtualWall, aligned_torque, observer_model
from nldob.apps.paper.operators import RandomIntentOperator
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.results import Estimation, EstimationCase, GainRow, GainTradeoff
from nldob.observers.nonlinear import NonlinearDisturbanceObserver
from nldob.typing import Vector

#: Free-space intent: pass band [Hz] and RMS [m]; wall intent: pass band [Hz], RMS [m], offset [m], start [m].
FREE_INTENT = ((0.2, 3.0), 0.015)
WALL_INTENT = ((0.2, 2.0), 0.010, 0.020, -0.005)


def logs(params: Parameters, duration: float) -> dict[str, loop.Log]:
    """Free-space and wall logs (``"free"``, ``"wall"``) with the arm and the open-loop controller."""
    T = params.control.period
    rng = np.random.default_rng(params.seed)
    free_band, free_rms = FREE_INTENT
    wall_band, wall_rms, wall_offset, wall_start = WALL_INTENT
    hand = params.hands.arm
    free = RandomIntentOperator(hand, duration, T, free_band, free_rms, 0.0, rng)
    wall = RandomIntentOperator(hand, duration, T, wall_band, wall_rms, wall_offset, rng, start=wall_start)
    K = params.control.wall_stiffness
    return {
        "free": loop.run(params, OpenLoop(VirtualWall(0.0)), free, np.random.default_rng(params.seed + 1)),
        "wall": loop.run(params, OpenLoop(VirtualWall(K)), wall, np.random.default_rng(params.seed + 2)),
    }


def observe(params: Parameters, log: loop.Log, gain: float, ideal: bool = False, limit: float | None = None) -> Vector:
    """The library observer over a log: measured signals, or (``ideal``) the true position and its difference."""
    obs = NonlinearDisturbanceObserver(observer_model(params), gain=gain, dt=params.control.period, limit=limit)
    x = log.x if ideal else log.x_meas
    v = np.concatenate([[0.0], np.diff(log.x) / params.control.period]) if ideal else log.v_meas
    torque = aligned_torque(log.command, np.concatenate([[0.0], log.command[:-1]]), params.torque_timing)
    return obs.estimate(x[:, None], v[:, None], torque[:, None])[:, 0]


def gain_tradeoff(params: Parameters, runs: dict[str, loop.Log], count: int) -> GainTradeoff:
    """Quantization noise, tracking error and total error of the estimate over ``count`` gains from 5 to 1000 N s/m."""
    gains = np.geomspace(5.0, 1000.0, count)
    rows = []
    for c in gains:
        noise = tracking = total = 0.0
        samples = 0
        for log in runs.values():
            measured, clean = observe(params, log, float(c)), observe(params, log, float(c), ideal=True)
            noise += float(np.sum((measured - clean) ** 2))
            tracking += float(np.sum((clean - log.force) ** 2))
            total += float(np.sum((measured - log.force) ** 2))
            samples += log.t.size
        rows.append(
            GainRow(
                gain=float(c),
                cutoff_hz=float(c / params.device.mass / (2 * math.pi)),
                noise_rms_n=math.sqrt(noise / samples),
                predicted_noise_n=float(c * params.velocity_noise),
                tracking_rms_n=math.sqrt(tracking / samples),
                total_rms_n=math.sqrt(total / samples),
            )
        )
    totals = np.array([row.total_rms_n for row in rows])
    best = int(np.argmin(totals))
    chosen = float(gains[best])
    if len(rows) >= 3:
        i = int(np.clip(best, 1, len(rows) - 2))
        u = np.log(gains[i - 1 : i + 2])
        a, b, _ = np.polyfit(u, totals[i - 1 : i + 2], 2)
        if a > 0:
            chosen = float(np.exp(np.clip(-b / (2 * a), u[0], u[-1])))
    return GainTradeoff(rows=tuple(rows), chosen=chosen)


def case(params: Parameters, log: loop.Log, gain: float) -> EstimationCase:
    """The limited estimate against the sensor (RMS, peak, lag) and against the true force."""
    T = params.control.period
    est = observe(params, log, gain, limit=params.control.observer_limit)
    versus_sensor = metrics.summarize(est, log.sensed, T)
    versus_truth = metrics.summarize(est, log.force, T)
    return EstimationCase(
        rms_n=versus_sensor.rms,
        peak_n=versus_sensor.peak,
        lag_ms=1e3 * versus_sensor.lag_s,
        sensed_rms_n=versus_sensor.truth_rms,
        rms_vs_true_n=versus_truth.rms,
        saturated_fraction=float(np.mean(np.abs(log.command) >= params.sensors.saturation)),
        t=log.t,
        sensed=log.sensed,
        estimate=est,
    )


def estimation(params: Parameters, runs: dict[str, loop.Log], gain: float) -> Estimation:
    """Both cases of Figs. 2-3."""
    return Estimation(free=case(params, runs["free"], gain), wall=case(params, runs["wall"], gain))
