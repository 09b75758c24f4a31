"""The benchmark's tables: microseconds per sample and the ratios to one ``pinocchio.aba`` and to the baseline.

Ratios are of the minima over the repeats (the runs least disturbed by other
processes); the medians are shown beside them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from nldob.apps.bench.timing import Timing


@dataclass
class RobotBench:
    """Every timing of one robot, with the floor and the straightforward implementation."""

    label: str
    nv: int
    floor: Timing
    straightforward: Timing
    lean: Timing
    timings: list[Timing] = field(default_factory=list)

    def get(self, name: str) -> Timing:
        """The timing called ``name``."""
        return next(timing for timing in self.timings if timing.name == name)


def format_robot_table(results: Sequence[RobotBench]) -> str:
    """One block per robot: microseconds per sample and the ratios to the floor and to the straightforward code."""
    lines = []
    for res in results:
        floor, naive, lean = res.floor, res.straightforward, res.lean
        lines.append(
            f"{res.label} (nv = {res.nv}): floor = one pinocchio.aba {floor.minimum * 1e6:.2f} us "
            f"(median {floor.median * 1e6:.2f}); straightforward {naive.minimum * 1e6:.2f} us "
            f"(median {naive.median * 1e6:.2f}) = {naive.minimum / floor.minimum:.1f} x floor; "
            f"lean straightforward {lean.minimum * 1e6:.2f} us = {lean.minimum / floor.minimum:.1f} x floor"
        )
        width = max([34, *(len(timing.name) for timing in res.timings)])
        lines.append(
            f"  {'operation':<{width}} {'min us':>8} {'median':>8} {'x floor':>8} "
            f"{'straightforward / this':>23} {'lean / this':>12}"
        )
        for timing in res.timings:
            lines.append(
                f"  {timing.name:<{width}} {timing.minimum * 1e6:>8.2f} {timing.median * 1e6:>8.2f} "
                f"{timing.minimum / floor.minimum:>8.2f} {naive.minimum / timing.minimum:>23.1f} "
                f"{lean.minimum / timing.minimum:>12.1f}"
            )
        lines.append("")
    return "\n".join(lines)


def format_dof_table(results: Sequence[RobotBench]) -> str:
    """Cost against the number of degrees of freedom (minima, microseconds per sample, and ratio to aba)."""
    columns = (
        ("ndob update", "ndob backward_euler update"),
        ("ndob estimate", "ndob backward_euler estimate"),
        ("mom. update", "momentum exact update"),
        ("mom. estimate", "momentum exact estimate"),
    )
    header = f"{'robot':<16} {'nv':>3} {'aba':>6} " + " ".join(f"{title:>13} {'x':>5}" for title, _ in columns)
    lines = [header + f" {'straightfwd':>11} {'x':>5}"]
    for res in results:
        floor = res.floor.minimum
        cells = [f"{res.label:<16} {res.nv:>3} {floor * 1e6:>6.2f}"]
        for _, name in columns:
            value = res.get(name).minimum
            cells.append(f"{value * 1e6:>13.2f} {value / floor:>5.2f}")
        cells.append(f"{res.straightforward.minimum * 1e6:>11.2f} {res.straightforward.minimum / floor:>5.1f}")
        lines.append(" ".join(cells))
    return "\n".join(lines)
