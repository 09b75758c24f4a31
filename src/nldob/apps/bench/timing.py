"""Timers: seconds per sample of a loop of calls, minima and medians over round-robin repeats.

Each time is taken with :func:`time.perf_counter` over a loop of calls through
a log of states (:func:`sample_log`), repeated round-robin so that load from
other processes falls on every timed operation alike; the minimum over the
repeats is the least disturbed estimate of the cost on a shared machine.
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from nldob.model import RobotModel
from nldob.typing import Matrix, Vector

#: Half-width of the uniform jitter of the benchmark's irregular stamps (seconds).
JITTER = 2e-5


@dataclass
class Timing:
    """Seconds per sample of one benchmarked operation."""

    name: str
    median: float
    minimum: float


def sample_log(robot: RobotModel, samples: int, seed: int = 0, dt: float = 1e-3) -> tuple[Matrix, Matrix, Matrix]:
    """A smooth random log (Q, V, TAU): q integrated from a random-walk v, random torques."""
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.normal(0.0, 0.5, robot.nv)
    Q, V = np.empty((samples, robot.nq)), np.empty((samples, robot.nv))
    for k in range(samples):
        Q[k], V[k] = q, v
        q = np.asarray(pin.integrate(robot.model, q, v * dt), dtype=np.float64)
        v = v + rng.normal(0.0, 0.2, robot.nv)
    return Q, V, rng.normal(0.0, 1.0, (samples, robot.nv))


def jittered_steps(samples: int, dt: float = 1e-3, seed: int = 0) -> Vector:
    """Steps (samples,) of jittered stamps: ``dt`` +- :data:`JITTER`, uniform (none equals ``dt``: no folded step)."""
    steps: Vector = dt + np.random.default_rng(seed).uniform(-JITTER, JITTER, samples)
    return steps


def per_sample(runs: Sequence[tuple[str, Callable[[], object]]], samples: int, repeat: int) -> list[Timing]:
    """Median and minimum per sample of each ``run()`` (each handles ``samples`` samples).

    The runs are timed round-robin, ``repeat`` times each after one warm-up
    call (caches, lazily built models and pools); the garbage collector is off
    while timing.
    """
    for _, run in runs:
        run()
    times: list[list[float]] = [[] for _ in runs]
    gc.disable()
    try:
        for _ in range(repeat):
            for (_, run), spent in zip(runs, times, strict=True):
                start = time.perf_counter()
                run()
                spent.append((time.perf_counter() - start) / samples)
    finally:
        gc.enable()
    return [Timing(name, statistics.median(spent), min(spent)) for (name, _), spent in zip(runs, times, strict=True)]
