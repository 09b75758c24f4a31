"""The paper's experiments in simulation, and :func:`run_all`, which runs them in order.

1. :mod:`~nldob.apps.paper.experiments.estimation`: force estimation (Figs. 2-3) and the observer gain.
2. :mod:`~nldob.apps.paper.experiments.timing`: the observer's torque alignment, limits against the timing.
3. :mod:`~nldob.apps.paper.experiments.stability`: stability limits against a virtual wall, per hand.
4. :mod:`~nldob.apps.paper.experiments.friction`: the limits against friction at micro-motion.
5. :mod:`~nldob.apps.paper.experiments.transparency`: transparency bandwidth (Fig. 4).
6. :mod:`~nldob.apps.paper.experiments.sensitivity`: the observer gain, the hand, the amplifier.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

from nldob.apps.paper.experiments import estimation, friction, sensitivity, stability, timing, transparency
from nldob.apps.paper.parameters import Parameters
from nldob.apps.paper.resolution import FULL, Progress, Resolution
from nldob.apps.paper.results import GainTradeoff, Results

T = TypeVar("T")


def run_all(params: Parameters, resolution: Resolution = FULL, progress: Progress | None = None) -> Results:
    """Run every experiment with ``params`` at ``resolution`` and collect the results."""
    say = progress or (lambda message: None)
    timings: dict[str, float] = {}

    def timed(name: str, work: Callable[[], T]) -> T:
        start = time.perf_counter()
        value = work()
        timings[name] = time.perf_counter() - start
        return value

    say("estimation: simulating free-space and wall logs")
    logs = timed("estimation logs", lambda: estimation.logs(params, resolution.estimation_s))
    if params.control.observer_gain is None:
        say("estimation: observer gain from the noise/bandwidth trade-off")
        tradeoff = timed("gain trade-off", lambda: estimation.gain_tradeoff(params, logs, resolution.gains))
    else:
        tradeoff = GainTradeoff(rows=(), chosen=params.control.observer_gain)
    gain = tradeoff.chosen
    gains = tuple(sorted({gain, *resolution.grid_gains}))
    est = timed("estimation", lambda: estimation.estimation(params, logs, gain))
    say("timing: torque alignment and the timing sweeps")
    alignment = timed("torque alignment", lambda: timing.alignment(params, gain, resolution.alignment_s))
    sweep = timed("timing sweep", lambda: timing.timing_sweep(params, gain, resolution.sweep_points))
    stab = timed("stability", lambda: stability.stability(params, gain, resolution, say, gains))
    fric = timed("friction", lambda: friction.friction_study(params, gain, resolution, say, stab.nonlinear))
    trans = timed(
        "transparency",
        lambda: transparency.transparency_runs(
            params, gain, resolution.transparency_s, say, resolution.repeats, resolution.excitations, gains
        ),
    )
    sens = timed("sensitivity", lambda: sensitivity.sensitivity(params, gain, resolution, say))
    return Results(
        params=params,
        resolution=resolution,
        observer_gain=gain,
        tradeoff=tradeoff,
        estimation=est,
        alignment=alignment,
        stability=stab,
        timing=sweep,
        friction=fric,
        transparency=trans,
        sensitivity=sens,
        timings=timings,
    )
