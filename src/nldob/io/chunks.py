r"""A joint log read a chunk of rows at a time: the one reader every format shares.

Each format (:mod:`nldob.io.csv`, :mod:`nldob.io.npz`, :mod:`nldob.io.bag`)
checks its structure (header, arrays, topic, joints) when it is opened and
then only yields its rows as they are in the file (:class:`RawChunk`: the
time column as written, integers included, and a label naming each row as the
file does). Everything else is done here, once, for every chunk and every
caller, so that no path can differ:

- the numbers are checked (:func:`~nldob.io.log.check_values`: non-finite
  cells, time not increasing, across the joins of chunks too);
- the time unit is decided from the *whole* time column
  (:func:`~nldob.io.log.guess_time_scale`: whether every value is an integer,
  and the median raw step, found by :class:`~nldob.io.timeline.Timeline` over a
  spill file of the times measured from the first sample), in one pass over
  the log (:meth:`LogChunks.scan`), and then applied identically to every
  chunk (:class:`~nldob.io.log.TimeScale`: integers subtracted as integers);
- logger artefacts are undone in the same scan (:mod:`nldob.io.artefacts`): rows
  repeating the previous row in every channel are dropped (compared across the
  joins of chunks too) and counted in the notes, and stamps jittered around a
  robot clock are rebuilt on its ticks (``clock="auto"``; ``"logged"``,
  ``"uniform"``), each stamp from itself, so that every chunking gives the same
  times; rows are numbered (``start``, ``stop``) without the repeats;
- velocities the log lacks are differentiated chunk by chunk by
  :class:`~nldob.io.derivative.RunningDerivative` (equal bit for bit to
  ``numpy.gradient`` of the whole log, given the log's
  :attr:`~nldob.io.timeline.Timeline.uniform_step`);
- every array of a chunk is a new C-contiguous float64 array.

Reading a whole log (:meth:`LogChunks.read`, hence :func:`nldob.read_log`) is
concatenating these chunks: the raw chunks of the scan are kept in memory
instead of being read a second time, and go through the same steps.
Memory of the chunked reading: two chunks of rows and 8 bytes a repeated row, and 16 bytes a sample on disk.
"""

from __future__ import annotations

import os
import tempfile
import warnings
import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from nldob.exceptions import InvalidParameterError, LogFormatError, LogWarning
from nldob.io import timeline as timeline_blocks
from nldob.io.artefacts import (
    ChannelRange,
    Clock,
    RepeatFinder,
    TickClock,
    UniformClock,
    check_clock,
    frozen_warning,
    kept_to_raw,
    repeat_note,
    tick_clock,
    without,
)
from nldob.io.derivative import RunningDerivative
from nldob.io.log import (
    JointLog,
    TimeScale,
    check_values,
    derived_scheme,
    differentiated_note,
    guess_time_scale,
    integral,
)
from nldob.io.timeline import Timeline
from nldob.typing import Matrix, Vector

#: Rows per chunk by default: 3.7 MB of a 9-joint log's numbers (t and 3 x 9 columns of float64).
CHUNK_ROWS = 1 << 14


@dataclass
class RawChunk:
    """Rows ``offset .. offset + len(t) - 1`` as the file has them, not yet checked.

    Attributes:
        offset: Index of the first row in the log.
        t: The time column as written (int64 or float64, (m,)); in seconds only once scaled.
        position: Joint positions (m, n), columns in the log's joint order.
        velocity: Logged velocities (m, n); anything in the columns to differentiate.
        effort: Applied efforts (m, n).
        row_label: Names row k of the chunk as the file does (``"line 12"``, ``"sample 7"``).
    """

    offset: int
    t: npt.NDArray[np.generic]
    position: Matrix
    velocity: Matrix
    effort: Matrix
    row_label: Callable[[int], str]


class LogChunks(ABC):
    """A log opened for chunked reading (see the module docstring).

    Attributes:
        path: The log's file (or bag directory).
        source: The log's name, for messages.
        joint_names: The columns' joints (the robot's order when opened with joints).
        differentiated: Columns whose velocity is differentiated (the log has none).
        rows: Rows per chunk.
        start_ns: The epoch of ``t = 0`` in integer nanoseconds, as :attr:`JointLog.start_ns` (0 but for a bag).
        clock: How the stamps become times (:data:`nldob.io.artefacts.Clock`).
    """

    path: Path
    source: str
    joint_names: tuple[str, ...]
    differentiated: tuple[int, ...]
    rows: int
    start_ns: int
    #: The format's notes, known when it is opened (joints ignored, samples held, ...).
    _opened_notes: tuple[str, ...]
    #: The format's time unit when it has one (a bag's nanosecond stamps); ``None``: guessed from the column.
    _fixed_scale: TimeScale | None

    def __init__(self, path: str | os.PathLike[str], rows: int, clock: Clock = "auto") -> None:
        """The file, the chunk size and the clock; the format's reader sets the rest."""
        if rows < 1:
            raise InvalidParameterError(f"rows must be at least 1, got {rows}")
        self.clock = check_clock(clock)
        self.path = Path(path)
        self.source = self.path.name
        self.rows = rows
        self.start_ns = 0
        self.differentiated = ()
        self._opened_notes = ()
        self._fixed_scale = None
        self._scale: TimeScale | None = None
        self._spill: IO[bytes] | None = None  # the times of the scan: float64 as written, or int64 from the first
        self._kept: list[RawChunk] | None = None  # raw chunks kept by read() instead of reading the file again
        self._dropped = np.empty(0, dtype=np.int64)  # raw indices of the repeated rows (found by the scan)
        self._rebuilt: TickClock | UniformClock | None = None  # the clock the times are rebuilt on
        self._scan_notes: tuple[str, ...] = ()  # the repeats' and the clock's notes
        #: The warning of the log's dead or frozen channels, found by the scan (``None``: none).
        self.frozen: str | None = None

    @property
    def notes(self) -> tuple[str, ...]:
        """What was done to the data on the way in, as :attr:`JointLog.notes`.

        The time unit's, the repeats' and the clock's notes need the whole log, so it is scanned
        (:meth:`scan`) if it was not yet.
        """
        scale = self.scan()
        return (
            *self._opened_notes,
            *scale.notes,
            *self._scan_notes,
            *differentiated_note(self.joint_names, self.differentiated),
        )

    def scan(self) -> TimeScale:
        """Read the log once, checking every number, and decide its time unit from the whole time column.

        Done once (later calls return the same); :meth:`times`, :meth:`chunks` and :attr:`notes` call it.
        """
        if self._scale is None:
            self._scale = self._scan()
        return self._scale

    def times(self) -> Iterator[Vector]:
        """The log's times in seconds, chunk by chunk (the first call reads and checks the whole log)."""
        scale = self.scan()
        spill = self._spill
        if spill is None:  # pragma: no cover - scan() spills
            return
        kept = 0
        for t in _spilled_seconds(spill, scale, self._dropped, self.rows):
            yield self._clocked(t, kept)
            kept += t.size

    def _clocked(self, t: Vector, offset: int) -> Vector:
        """Times ``t`` in seconds of kept rows ``offset ..`` on the log's clock (stamps rebuilt or not)."""
        if isinstance(self._rebuilt, TickClock):
            return self._rebuilt(t)
        if isinstance(self._rebuilt, UniformClock):
            return self._rebuilt.rows(offset, t.size)
        return t

    def chunks(self, uniform_step: float | None, start: int = 0, stop: int | None = None) -> Iterator[JointLog]:
        """Rows ``start .. stop - 1`` (``None``: to the end) as logs of at most :attr:`rows` samples.

        Args:
            uniform_step: The log's :attr:`~nldob.io.timeline.Timeline.uniform_step`
                (for differentiated velocities).
            start: First row. A window that starts inside the log unwraps the
                differentiated angles from its own first row, so those
                velocities equal the whole log's to rounding (exactly, where no
                angle wrapped before ``start``).
            stop: Row after the last (``None``: the log's end).
        """
        scale, notes = self.scan(), self.notes
        columns = list(self.differentiated)
        if not columns:
            for raw in self._rows(start, stop):
                yield from self._trimmed(scale, raw, None, start, stop, notes)
            return
        derivative = RunningDerivative(uniform_step)
        pending: tuple[RawChunk, Vector] | None = None
        # from the left neighbour of row ``start`` to the right neighbour of row ``stop - 1``
        for raw in self._rows(max(start - 1, 0), None if stop is None else stop + 1):
            t = self._clocked(scale.seconds(raw.t), raw.offset)
            velocity = derivative.push(t, raw.position[:, columns])
            if pending is not None:
                yield from self._trimmed(scale, pending[0], velocity, start, stop, notes)
            pending = (raw, t)
        if pending is not None:
            yield from self._trimmed(scale, pending[0], derivative.finish(), start, stop, notes)

    def read(self) -> JointLog:
        """The whole log: its chunks concatenated (the raw rows of the scan kept in memory, not read again)."""
        if self._scale is None:
            self._kept = []
        try:
            self.warn_frozen()
            uniform_step = None
            if self.differentiated:
                steps = np.diff(np.concatenate([np.empty(0), *self.times()]))
                uniform_step = float(steps[0]) if steps.size and bool((steps == steps[0]).all()) else None
            parts = list(self.chunks(uniform_step))
        finally:
            self._kept = None
        fields = {name: np.concatenate([getattr(part, name) for part in parts]) for name in _FIELDS}
        return JointLog(
            t=np.concatenate([part.t for part in parts]),
            **fields,
            joint_names=self.joint_names,
            source=self.source,
            notes=self.notes,
            start_ns=self.start_ns,
            velocity_scheme=derived_scheme(len(self.differentiated), len(self.joint_names)),
            path=os.fspath(self.path),
        )

    def _scan(self) -> TimeScale:
        """The scan pass: check every chunk, find the repeats, spill its times, find the unit and the clock."""
        floats, relative = tempfile.TemporaryFile(), tempfile.TemporaryFile()  # as written; integers from the first
        try:
            samples, start, whole = 0, 0, True
            repeats, labels, ranges = RepeatFinder(), [], ChannelRange()
            measured = self._measured()
            for raw in self._checked(0, None):
                if samples == 0:
                    whole = integral(raw.t)
                    start = int(raw.t[0]) if whole else 0
                else:
                    whole = whole and integral(raw.t)
                np.ascontiguousarray(raw.t, dtype=np.float64).tofile(floats)
                if whole:
                    (np.asarray(raw.t).astype(np.int64) - np.int64(start)).tofile(relative)
                repeats.push(np.hstack([raw.position, raw.velocity[:, measured], raw.effort]).astype(np.float64))
                labels.append((raw.offset, raw.row_label))
                ranges.push(position=raw.position, effort=raw.effort)
                samples += len(raw.t)
                if self._kept is not None:
                    self._kept.append(raw)
            if samples == 0:
                raise LogFormatError(self._no_samples())
            self._dropped = dropped = repeats.finish()
            if self._fixed_scale is not None:
                scale = self._fixed_scale
            else:
                kept = samples - dropped.size
                median = None
                if whole and kept > 1:
                    spilled = _spilled(relative, np.int64, dropped, timeline_blocks.BLOCK)
                    blocks = (b.astype(np.float64) for b in spilled)
                    median = Timeline.of(blocks, np.inf).median_step
                scale = guess_time_scale(kept, whole, start, median)
        except BaseException:
            floats.close()
            relative.close()
            raise
        spill, closed = (relative, floats) if scale.factor is not None else (floats, relative)
        closed.close()
        self._spill = spill
        weakref.finalize(self, spill.close)  # closed with the reader (no "unclosed file" warning when it is collected)
        self._scan_notes = (*self._repeats_note(samples, labels), *self._decide_clock(scale))
        self.frozen = frozen_warning(self.source, ranges.frozen(self.joint_names) if samples > 1 else [])
        return scale

    def warn_frozen(self) -> None:
        """Warn of the dead or frozen channels (:attr:`frozen`), scanning the log if it is not yet.

        The readers' entries call it once per opened log (:meth:`read`, and
        :meth:`nldob.estimation.source.LogSource.open` for a log not opened before), so that a log opened
        again with its timeline known is not warned of twice.
        """
        self.scan()
        if self.frozen is not None:
            warnings.warn(self.frozen, LogWarning, stacklevel=3)

    def _measured(self) -> list[int]:
        """The columns whose velocity is in the log."""
        return [j for j in range(len(self.joint_names)) if j not in self.differentiated]

    def _repeats_note(self, samples: int, labels: list[tuple[int, Callable[[int], str]]]) -> list[str]:
        """The note of the repeated rows found by the scan, naming the first as the file does."""
        if not self._dropped.size:
            return []
        first = int(self._dropped[0])
        offset, label = next((o, f) for o, f in reversed(labels) if o <= first)
        return repeat_note(int(self._dropped.size), samples, label(first - offset))

    def _decide_clock(self, scale: TimeScale) -> list[str]:
        """Set the clock the times are rebuilt on (:attr:`clock`); its note."""
        if self.clock == "logged" or self._spill is None:
            return []
        spill, dropped = self._spill, self._dropped

        def seconds() -> Iterator[Vector]:
            return _spilled_seconds(spill, scale, dropped, timeline_blocks.BLOCK)  # the timeline's memory bound

        median = Timeline.of(seconds(), np.inf).median_step
        if self.clock == "uniform":
            if median is None:
                return []
            first = next(seconds())
            self._rebuilt = UniformClock(float(first[0]), median)
        else:
            self._rebuilt = tick_clock(seconds, median)
        return [] if self._rebuilt is None else [self._rebuilt.note()]

    def _rows(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        """Kept rows ``start .. stop - 1`` (numbered without the repeats; a chunk may run past ``stop``)."""
        dropped = self._dropped
        raw_stop = None if stop is None else kept_to_raw(dropped, stop)
        for raw in self._checked(kept_to_raw(dropped, start), raw_stop):
            offset, keep = without(dropped, raw.offset, len(raw.t))
            if keep.size == len(raw.t):
                yield RawChunk(offset, raw.t, raw.position, raw.velocity, raw.effort, raw.row_label)
            elif keep.size:
                label = raw.row_label
                yield RawChunk(
                    offset,
                    raw.t[keep],
                    raw.position[keep],
                    raw.velocity[keep],
                    raw.effort[keep],
                    lambda k, label=label, keep=keep: label(int(keep[k])),  # type: ignore[misc]
                )

    def _trimmed(
        self,
        scale: TimeScale,
        raw: RawChunk,
        derived: Matrix | None,
        start: int,
        stop: int | None,
        notes: tuple[str, ...],
    ) -> Iterator[JointLog]:
        """``raw`` in seconds, its derived velocities in, cut to rows ``start .. stop - 1`` (nothing if none).

        The rows read beyond the window (its neighbours ``start - 1`` and
        ``stop``, differentiated as the ends of a log) are dropped.
        """
        a = max(start - raw.offset, 0)
        b = len(raw.t) if stop is None else min(len(raw.t), stop - raw.offset)
        if a >= b:
            return
        velocity = np.array(raw.velocity, dtype=np.float64)
        if derived is not None:
            velocity[:, list(self.differentiated)] = derived
        rows = slice(a, b)
        yield JointLog(
            np.ascontiguousarray(self._clocked(scale.seconds(raw.t), raw.offset)[rows]),
            np.ascontiguousarray(raw.position[rows], dtype=np.float64),
            np.ascontiguousarray(velocity[rows]),
            np.ascontiguousarray(raw.effort[rows], dtype=np.float64),
            self.joint_names,
            self.source,
            notes,
            start_ns=self.start_ns,
            velocity_scheme=derived_scheme(len(self.differentiated), len(self.joint_names)),
        )

    def _checked(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        """The format's rows from ``start`` (a chunk may run past ``stop``), every number checked.

        Time must increase from the last row of one chunk to the first of the next too. Rows kept by
        :meth:`read` were checked when they were read.
        """
        if self._kept is not None and self._scale is not None:
            for raw in self._kept:
                if raw.offset + len(raw.t) > start and (stop is None or raw.offset < stop):
                    yield raw
            return
        measured = self._measured()
        fixed = self._fixed_scale
        unit = "" if fixed is None else " s"  # t as written while its unit is not known yet

        def column(field: str, j: int) -> str:
            return self._column_label(field, measured[j] if field == "velocity" else j)

        previous: npt.NDArray[np.generic] | None = None
        for raw in self._raw(start, stop):
            if len(raw.t) == 0:
                continue
            t: npt.NDArray[Any] = raw.t if fixed is None else fixed.seconds(raw.t)
            if previous is not None:
                check_values(self.source, np.array([previous[-1], t[0]]), {}, _joined(raw.row_label), _no_column, unit)
            fields = {"position": raw.position, "velocity": raw.velocity[:, measured], "effort": raw.effort}
            check_values(self.source, t, fields, raw.row_label, column, unit)
            previous = t
            yield raw

    def _no_samples(self) -> str:
        """The message for a log without samples."""
        return f"{self.source} has no samples"

    @abstractmethod
    def _raw(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        """Rows from ``start`` until ``stop`` (or the end; a chunk may run past ``stop``), as written."""

    @abstractmethod
    def _column_label(self, field: str, j: int) -> str:
        """How the format names field ``field`` of column ``j`` (``"column 'position.J'"``...)."""


_FIELDS = ("position", "velocity", "effort")


def _spilled(
    spill: IO[bytes], dtype: type[np.generic], dropped: npt.NDArray[np.int64], rows: int
) -> Iterator[npt.NDArray[Any]]:
    """The spilled times of the kept rows (the repeats ``dropped`` left out), about ``rows`` at a time, as written."""
    position, offset = 0, 0
    while True:
        spill.seek(position)  # each call reads from its own place: two may run at once
        raw = spill.read(8 * rows)
        if not raw:
            return
        position += len(raw)
        block = np.frombuffer(raw, dtype=dtype)
        _, keep = without(dropped, offset, block.size)
        offset += block.size
        if keep.size:
            yield block if keep.size == block.size else block[keep]


def _spilled_seconds(spill: IO[bytes], scale: TimeScale, dropped: npt.NDArray[np.int64], rows: int) -> Iterator[Vector]:
    """The kept rows' stamps in seconds (before any clock), about ``rows`` at a time."""
    if scale.factor is None:
        for block in _spilled(spill, np.float64, dropped, rows):
            yield np.array(block, dtype=np.float64)
    else:
        for block in _spilled(spill, np.int64, dropped, rows):
            yield scale.from_relative(block)


def _joined(row_label: Callable[[int], str]) -> Callable[[int], str]:
    """Labels of the pair (last row of a chunk, first of the next): row 1 of the pair is the chunk's row 0."""
    return lambda k: row_label(k - 1)


def _no_column(field: str, j: int) -> str:  # pragma: no cover - a join is checked for time only
    return f"{field} {j}"
