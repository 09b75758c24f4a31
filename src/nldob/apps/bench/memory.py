"""Memory tracing with :mod:`tracemalloc`: nothing may grow per update, ``estimate`` must be linear in N.

The traced size left after many updates must not grow with their number, and
the traced peak of ``estimate`` must grow with the log length by about one
output row per sample (nothing larger is kept per sample).
"""

from __future__ import annotations

import gc
import tracemalloc
from collections.abc import Sequence
from dataclasses import dataclass

from nldob.apps.bench.timing import sample_log
from nldob.model import RobotModel
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver, Observer
from nldob.typing import Matrix, Vector

NDOB_GAIN = 50.0  # N m s/rad; any positive value costs the same
MOMENTUM_GAIN = 50.0  # rad/s


@dataclass
class MemoryReport:
    """Traced memory of one observer: left after n1 and n2 updates, and ``estimate`` peaks for two log lengths."""

    label: str
    update_growth_bytes: tuple[int, int]
    updates: tuple[int, int]
    estimate_peaks: tuple[int, int]
    lengths: tuple[int, int]
    output_bytes_per_sample: int

    def __str__(self) -> str:
        """One line: memory left after the updates, the estimate peaks and their growth per sample."""
        (g1, g2), (u1, u2) = self.update_growth_bytes, self.updates
        (p1, p2), (n1, n2) = self.estimate_peaks, self.lengths
        per_sample = (p2 - p1) / (n2 - n1)
        return (
            f"{self.label:<28} update: {g1:+d} B left after {u1} updates, {g2:+d} B after {u2}; "
            f"estimate peak {p1 / 1e3:.0f} kB at N={n1}, {p2 / 1e3:.0f} kB at N={n2}: "
            f"{per_sample:.0f} B per sample = {per_sample / self.output_bytes_per_sample:.2f} x the output row"
        )


def update_growth(obs: Observer, rows: Sequence[tuple[Vector, Vector, Vector]], updates: int) -> int:
    """Traced bytes still allocated after ``updates`` more updates than a warm-up of ``len(rows)``."""
    obs.reset()
    for q, v, tau in rows:
        obs.update(q, v, tau)
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for k in range(updates):
            q, v, tau = rows[k % len(rows)]
            obs.update(q, v, tau)
        gc.collect()
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    return after - before


def estimate_peak(obs: Observer, Q: Matrix, V: Matrix, TAU: Matrix) -> int:
    """Traced peak bytes of one ``estimate`` call, its result included (after a warm-up on 3 samples)."""
    obs.estimate(Q[:3], V[:3], TAU[:3])  # models and pools built once per observer are not per-sample memory
    gc.collect()
    tracemalloc.start()
    try:
        result = obs.estimate(Q, V, TAU)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    del result
    return peak


def memory_report(
    label: str, robot: RobotModel, lengths: tuple[int, int] = (2000, 4000), updates: tuple[int, int] = (1000, 4000)
) -> list[MemoryReport]:
    """Memory left by updates and the estimate peaks: the default discretization of the NDOB and momentum observer."""
    Q, V, TAU = sample_log(robot, max(lengths))
    rows = list(zip(Q[:100], V[:100], TAU[:100], strict=True))
    reports = []
    observers: tuple[tuple[str, Observer], ...] = (
        ("ndob backward_euler", NonlinearDisturbanceObserver(robot, gain=NDOB_GAIN)),
        ("momentum exact", MomentumObserver(robot, gain=MOMENTUM_GAIN)),
    )
    for name, obs in observers:
        peaks = tuple(estimate_peak(obs, Q[:n], V[:n], TAU[:n]) for n in lengths)
        growth = tuple(update_growth(obs, rows, count) for count in updates)
        reports.append(
            MemoryReport(
                f"{label} {name}", (growth[0], growth[1]), updates, (peaks[0], peaks[1]), lengths, 8 * robot.nv
            )
        )
    return reports
