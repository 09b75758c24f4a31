"""The command line's progress bar: ``tqdm``, drawn on standard error only when it is a terminal.

:class:`ProgressBar` adapts ``tqdm`` to the ``progress(done, total)``
callback of :func:`nldob.estimate_log` (and of the batch, counting logs), and
to the stages of the long reports (:meth:`ProgressBar.stage`: the validation
report, the paper reproduction, the benchmarks, the comparison). It counts in
the unit of the work (samples, logs, cases, stages) and shows the time left
when the total is known. ``tqdm(disable=None)`` turns itself off when the
stream is not a terminal (a pipe, a file, CI), so logs and captured output
stay free of carriage returns; ``quiet`` (the commands' ``--quiet``) turns it
off on a terminal too. :class:`StageBar` counts the stages of a command
whose work is a few steps (read each log, fit, write), each too long to leave
the terminal silent.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

from nldob.io.chunks import CHUNK_ROWS

#: Fewest rows per chunk of a streamed estimate that :func:`progress_rows` asks for.
MIN_PROGRESS_ROWS = 256
#: Steps of the bar :func:`progress_rows` aims at over a log.
PROGRESS_STEPS = 100


def progress_rows(samples: int, largest: int = CHUNK_ROWS) -> int:
    """Rows per chunk so that a log of ``samples`` advances the bar in about :data:`PROGRESS_STEPS` steps.

    The estimate does not depend on how the log is cut (:func:`nldob.estimation.estimate_chunks`): this
    only sets how often the bar moves, between :data:`MIN_PROGRESS_ROWS` and ``largest`` (the reader's
    chunk, :data:`nldob.io.chunks.CHUNK_ROWS`) rows.
    """
    return int(min(largest, max(MIN_PROGRESS_ROWS, samples // PROGRESS_STEPS)))


#: ``stages(name, done, total)``: stage ``name`` starts, ``done`` of ``total`` finished (:meth:`ProgressBar.stage`).
Stages = Callable[[str, int, int | None], None]


class ProgressBar:
    """``bar(done, total)`` advances the bar to ``done`` of ``total``; :meth:`close` ends its line.

    Args:
        label: Text before the bar (the command).
        stream: Where to draw (default: standard error).
        unit: What is counted: ``"samples"``, ``"logs"``, ``"cases"``, ``"stages"``.
        quiet: Draw nothing, even on a terminal.
    """

    def __init__(self, label: str, stream: TextIO | None = None, *, unit: str = "samples", quiet: bool = False) -> None:
        """Create the bar lazily, at the first call, when the total is known."""
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.unit = unit
        self.quiet = quiet
        self._bar: tqdm[None] | None = None

    def _open(self, total: int | None) -> tqdm[None]:
        if self._bar is None:
            self._bar = tqdm(
                total=total,
                desc=self.label,
                file=self.stream,
                disable=True if self.quiet else None,
                unit=" " + self.unit,
                unit_scale=self.unit == "samples",
            )
        return self._bar

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total`` (in :attr:`unit`)."""
        if total <= 0:
            return
        bar = self._open(total)
        bar.total = total
        bar.update(done - bar.n)

    def stage(self, name: str, done: int, total: int | None = None) -> None:
        """Show that stage ``name`` runs, ``done`` stages being finished of ``total`` (``None``: not known)."""
        bar = self._open(total)
        if total is not None:
            bar.total = total
        bar.set_description_str(f"{self.label}: {name}", refresh=False)
        bar.update(done - bar.n)
        bar.refresh()

    def close(self) -> None:
        """End the bar's line (nothing if none was drawn)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _count(value: int) -> str:
    """A count as the samples' bar shows it (tqdm's 12.3k from 1000 on, the integer below)."""
    return tqdm.format_sizeof(value) if value >= 1000 else str(value)


class StageBar(ProgressBar):
    """A bar counting ``total`` named stages: :meth:`begin` each, :meth:`finish` at the end.

    Args:
        label: Text before the bar (the command).
        total: How many times :meth:`begin` will be called.
        quiet: Draw nothing, even on a terminal.
        stream: Where to draw (default: standard error).
    """

    def __init__(self, label: str, total: int, *, quiet: bool = False, stream: TextIO | None = None) -> None:
        """Count from zero; nothing is drawn before the first stage."""
        super().__init__(label, stream, unit="stages", quiet=quiet)
        self.total = total
        self.started = 0
        self.current = ""

    def begin(self, name: str) -> None:
        """Show that stage ``name`` runs (the ones begun before it are done)."""
        self.current = name
        self.stage(name, min(self.started, self.total), self.total)
        self.started += 1

    def within(self, step: str, done: int, total: int) -> None:
        """Show the running stage's progress: its ``step``, ``done`` of ``total`` (``calibrate: residuals 12k/30k``).

        The stages' count stays where :meth:`begin` put it; the step and its count follow the stage's name.
        """
        if self.quiet:
            return
        counted = f"{_count(done)}/{_count(total)}" if total > 1 else ""
        self.stage(f"{self.current}: {step} {counted}".rstrip(), max(self.started - 1, 0), self.total)

    def finish(self) -> None:
        """Show every stage done and end the bar's line."""
        if self._bar is not None:
            self.stage("done", self.total, self.total)
        self.close()
