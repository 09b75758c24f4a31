r"""The batch's summary: one row per log, written to ``DIR/summary.csv``.

Columns: ``log`` (the log's path as reached from the inputs), ``status``
(``ok``, ``failed`` or ``skipped``: done by an earlier run, unchanged),
``samples``, ``duration`` (:math:`t_{N-1} - t_0` of the log, seconds),
``error`` (the one-line reason of a failure), then per joint ``peak.J``
(:math:`\max_k |\hat d_{k,J}|`) and ``rms.J``
(:math:`\sqrt{\frac1N\sum_k \hat d_{k,J}^2}`), and with time-parallel
segments ``bound`` (the bound on the stitched estimate's deviation from a
sequential run, :mod:`nldob.batch.segments`). Empty cells where a number does
not apply (a failed log).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from nldob.io.writers import Inputs, atomic_path

#: File name of the summary in the output directory.
SUMMARY = "summary.csv"
STATUSES: tuple[str, ...] = ("ok", "failed", "skipped")


@dataclass(frozen=True)
class LogSummary:
    """One log's row of the summary.

    Attributes:
        log: The log's path, as reached from the inputs.
        status: ``"ok"``, ``"failed"`` or ``"skipped"``.
        samples: Samples estimated (``None`` if failed).
        duration: The log's duration in seconds (``None`` if failed).
        error: Why it failed, in one line (empty otherwise).
        peak: largest absolute estimate per joint (empty if failed).
        rms: RMS of d̂ per joint (empty if failed).
        bound: Bound on the deviation of a time-parallel estimate (``None``: sequential).
        output: The estimate's file (empty if failed).
    """

    log: str
    status: str
    samples: int | None = None
    duration: float | None = None
    error: str = ""
    peak: tuple[float, ...] = field(default=())
    rms: tuple[float, ...] = field(default=())
    bound: float | None = None
    output: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values (for the manifest)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LogSummary:
        """The row back from :meth:`as_dict`."""
        values = dict(data)
        values["peak"], values["rms"] = tuple(values.get("peak", ())), tuple(values.get("rms", ()))
        return cls(**values)


@dataclass(frozen=True)
class BatchSummary:
    """Every log's row, and where the summary was written.

    Attributes:
        rows: One per log, in input order.
        joint_names: The robot's joints (the ``peak.J`` and ``rms.J`` columns).
        path: The summary CSV.
    """

    rows: tuple[LogSummary, ...]
    joint_names: tuple[str, ...]
    path: Path

    def count(self, status: str) -> int:
        """How many logs have ``status``."""
        return sum(row.status == status for row in self.rows)

    @property
    def failed(self) -> tuple[LogSummary, ...]:
        """The rows of the logs that failed."""
        return tuple(row for row in self.rows if row.status == "failed")

    @property
    def exit_code(self) -> int:
        """0 when every log is ok or skipped, 1 when any failed."""
        return 1 if self.failed else 0

    def __str__(self) -> str:
        """One line: the counts."""
        return (
            f"{len(self.rows)} logs: {self.count('ok')} ok, {self.count('skipped')} skipped, "
            f"{self.count('failed')} failed"
        )


def columns(joint_names: Sequence[str], segmented: bool) -> list[str]:
    """The summary's header."""
    header = ["log", "status", "samples", "duration", "error"]
    header += [f"peak.{joint}" for joint in joint_names] + [f"rms.{joint}" for joint in joint_names]
    return header + (["bound"] if segmented else [])


def write_summary(summary: BatchSummary, segmented: bool, inputs: Inputs = ()) -> Path:
    """Write ``summary.csv`` atomically (numbers as ``repr``, so they read back exactly), never over an input."""
    n = len(summary.joint_names)
    with atomic_path(summary.path, inputs) as temporary, temporary.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns(summary.joint_names, segmented))
        for row in summary.rows:
            numbers = list(row.peak) + list(row.rms) if row.peak else [""] * (2 * n)
            cells: list[Any] = [row.log, row.status, _cell(row.samples), _cell(row.duration), row.error, *numbers]
            writer.writerow(cells + ([_cell(row.bound)] if segmented else []))
    return summary.path


def _cell(value: float | int | None) -> str:
    return "" if value is None else repr(value)
