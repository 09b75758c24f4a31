"""Joint logs as CSV: a header ``t`` and ``position.J``, ``velocity.J``, ``effort.J`` per joint J.

The columns may come in any order; the names are the fields of
``sensor_msgs/JointState``. Positions are joint angles as logged (one column
per joint, continuous joints included). A joint without a ``velocity.J``
column has its velocity differentiated. Lines that are empty once a ``#``
comment is cut are skipped, before the header too (the ``# units:`` line
nldob's estimates open with); every message names the file's own (physical)
line.

:class:`CsvChunks` checks the header when it is opened and parses
:attr:`~nldob.io.chunks.LogChunks.rows` lines at a time with
``numpy.loadtxt``; when that fails, the chunk's lines are scanned with the
rules of :func:`raise_bad_cell` to name the line and column of the bad cell.
A time column of integers beyond float64's exact range (epoch nanoseconds) is
parsed again as int64, so that no nanosecond is lost. The checks, the time
unit and the differentiation are :mod:`nldob.io.chunks`'; :func:`read_csv` is
the concatenation of the chunks.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import re
import warnings
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from nldob.exceptions import LogFileNotFoundError, LogFormatError
from nldob.io.artefacts import Clock
from nldob.io.chunks import CHUNK_ROWS, LogChunks, RawChunk
from nldob.io.log import FIELDS, ExtraJoints, JointLog, check_unique, select_joints
from nldob.typing import Matrix


def read_csv(
    path: str | Path,
    joints: Sequence[str] | None = None,
    robot_name: str = "the robot",
    extra_joints: ExtraJoints = "error",
) -> JointLog:
    """Read a CSV joint log: :meth:`CsvChunks.read`.

    Args:
        path: The CSV file.
        joints: The robot's joint names, in the order wanted (``None``: the file's order).
        robot_name: For messages.
        extra_joints: ``"error"`` or ``"ignore"`` for joints not in ``joints``.

    Returns:
        The log, columns in the order of ``joints``.

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: A bad header or cell, a NaN, time not increasing, joints that do not fit.
    """
    return CsvChunks(path, joints, robot_name, extra_joints).read()


class CsvChunks(LogChunks):
    """A CSV joint log read by chunks of lines.

    Args:
        path: The CSV file.
        joints: The robot's joint names, in the order wanted (``None``: the file's order).
        robot_name: For messages.
        extra_joints: ``"error"`` or ``"ignore"`` for joints not in ``joints``.
        rows: Lines per chunk (comment and blank lines included).

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: A bad header or joints that do not fit.
    """

    def __init__(
        self,
        path: str | Path,
        joints: Sequence[str] | None = None,
        robot_name: str = "the robot",
        extra_joints: ExtraJoints = "error",
        rows: int = CHUNK_ROWS,
        clock: Clock = "auto",
    ) -> None:
        """Check the header; see the class docstring."""
        super().__init__(path, rows, clock)
        source = self.source
        header = self._header = read_header(self.path)
        check_unique(source, header, "column", lambda k: f"column {k + 1}")
        columns: dict[str, dict[str, int]] = {name: {} for name in FIELDS}
        for k, label in enumerate(header):
            if label == "t":
                continue
            field, _, joint = label.partition(".")
            if field not in columns or not joint:
                raise LogFormatError(
                    f"{source}: column {k + 1} {label!r} is not 't', 'position.J', 'velocity.J' or 'effort.J'"
                )
            columns[field][joint] = k
        if "t" not in header:
            raise LogFormatError(f"{source}: no 't' column (sample times in seconds); the header is {','.join(header)}")
        if not columns["position"]:
            raise LogFormatError(f"{source}: no 'position.J' column")
        names = list(columns["position"])
        indices, notes = select_joints(names, joints, source, robot_name, extra_joints, what="column 'position.J'")
        selected = [names[i] for i in indices]
        for joint in selected:
            if joint not in columns["effort"]:
                raise LogFormatError(f"{source}: no column 'effort.{joint}' (the applied torque of joint {joint!r})")
        self.joint_names = tuple(selected)
        self._opened_notes = tuple(notes)
        self._t = header.index("t")
        self._columns = {field: [columns[field].get(joint, -1) for joint in selected] for field in FIELDS}
        self.differentiated = tuple(j for j, k in enumerate(self._columns["velocity"]) if k < 0)
        self._velocity = [max(k, 0) for k in self._columns["velocity"]]  # a differentiated column reads any cell

    def _no_samples(self) -> str:
        return f"{self.source} has a header but no samples"

    def _column_label(self, field: str, j: int) -> str:
        return f"column '{field}.{self.joint_names[j]}'"

    def _raw(self, start: int, stop: int | None) -> Iterator[RawChunk]:
        try:
            with self.path.open(encoding="utf-8") as handle:
                line = _skip_rows(handle, 1 + start, self.source)  # lines read: the header and the rows before start
                offset = start
                while stop is None or offset < stop:
                    lines = list(itertools.islice(handle, self.rows))
                    if not lines:
                        return
                    chunk = self._chunk(lines, line + 1, offset)
                    line += len(lines)
                    if chunk is not None:
                        yield chunk
                        offset += len(chunk.t)
        except UnicodeDecodeError:
            _raise_undecodable(self.path)
            raise  # pragma: no cover - _raise_undecodable always raises

    def _chunk(self, lines: list[str], first: int, offset: int) -> RawChunk | None:
        """The rows of ``lines`` (the first is line ``first`` of the file); ``None`` if none is a row."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # lines without data: None
                data = np.loadtxt(lines, delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError as error:
            raise_bad_cell(self.source, self._header, enumerate(lines, first), error)
            raise  # pragma: no cover - raise_bad_cell always raises
        if data.shape[0] == 0:
            return None
        if data.shape[1] != len(self._header):
            raise_bad_cell(self.source, self._header, enumerate(lines, first), None)
        t: npt.NDArray[np.generic] = np.ascontiguousarray(data[:, self._t])
        if np.isfinite(t).all() and np.abs(t).max(initial=0.0) >= 2.0**53 and np.array_equal(t, np.round(t)):
            with contextlib.suppress(ValueError):  # cells such as 1.7e18: keep the floats
                t = np.loadtxt(lines, delimiter=",", usecols=[self._t], ndmin=1, dtype=np.int64)
        numbers = None if data.shape[0] == len(lines) else [n for n, text in enumerate(lines, first) if _cells(text)]

        def row_label(k: int) -> str:
            return f"line {first + k if numbers is None else numbers[k]}"

        def take(columns: Sequence[int]) -> Matrix:
            return np.ascontiguousarray(data[:, list(columns)]).reshape(len(data), len(columns))

        position, effort = take(self._columns["position"]), take(self._columns["effort"])
        return RawChunk(offset, t, position, take(self._velocity), effort, row_label)


def read_header(path: Path) -> list[str]:
    """The stripped labels of a CSV log's header, its first line that is not blank or a comment.

    Raises for a missing, unreadable or empty file.
    """
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # -sig: a byte-order mark (Excel) is dropped
            lines = (line for line in handle if _cells(line))  # comments and blank lines before the header
            first = next(csv.reader(lines), None)
    except FileNotFoundError as error:
        raise LogFileNotFoundError(f"log file not found: {path}") from error
    except UnicodeDecodeError:
        _raise_undecodable(path)
        raise  # pragma: no cover - _raise_undecodable always raises
    except OSError as error:
        raise LogFormatError(f"cannot read {path}: {error}") from error
    if not first:
        raise LogFormatError(f"{path.name} is empty: expected a header 't,position.J,velocity.J,effort.J,...'")
    return [label.strip() for label in first]


def _skip_rows(handle: TextIO, rows: int, source: str) -> int:
    """Read past ``rows`` rows (the header, then data lines) without parsing them; return the lines read.

    Comments and blank lines (before the header too) are not rows.
    """
    skipped = lines = 0
    while skipped < rows:
        text = handle.readline()
        if not text:
            raise LogFormatError(f"{source} has fewer than {rows - 1} samples")
        lines += 1
        skipped += bool(_cells(text))
    return lines


def _cells(text: str) -> str:
    """A line without its comment and line end: empty for a line ``numpy.loadtxt`` skips (spaces are a row)."""
    return text.split("#")[0].rstrip("\r\n")


#: A number as ``numpy.loadtxt`` reads it (no quotes, no digit separators).
_NUMBER = re.compile(r"\s*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)\s*", re.IGNORECASE)


def raise_bad_cell(source: str, header: list[str], lines: Iterable[tuple[int, str]], error: ValueError | None) -> None:
    """Raise a ``LogFormatError`` naming the first of the numbered ``lines`` (and column) numpy cannot read."""
    for line, text in lines:
        cells = _cells(text)
        if not cells:
            continue
        if not cells.strip():
            raise LogFormatError(f"{source}: line {line} holds only spaces; delete it or make it empty")
        row = cells.split(",")
        if len(row) != len(header):
            raise LogFormatError(f"{source}: line {line} has {len(row)} cells, the header has {len(header)}")
        for label, cell in zip(header, row, strict=True):
            if not _NUMBER.fullmatch(cell):
                shown = "empty" if not cell.strip() else repr(cell.strip())
                why = (
                    " (quoted cells are not read: write plain numbers)"
                    if '"' in cell or "'" in cell
                    else " (no digit separators)"
                    if "_" in cell
                    else ""
                )
                raise LogFormatError(f"{source}: line {line}, column {label!r}: {shown} is not a number{why}")
    detail = f": {error}" if error is not None else ""
    raise LogFormatError(f"{source}: numpy.loadtxt cannot read the numbers{detail}")


def _raise_undecodable(path: Path) -> None:
    """Raise a ``LogFormatError`` naming the first line of ``path`` that is not UTF-8 text, and its byte."""
    with path.open(encoding="utf-8", errors="surrogateescape") as handle:
        for line, text in enumerate(handle, start=1):
            undecoded = [ord(c) - 0xDC00 for c in text if "\udc80" <= c <= "\udcff"]
            if undecoded:
                raise LogFormatError(f"{path.name}: line {line} is not UTF-8 text (byte 0x{undecoded[0]:02x})")
    raise LogFormatError(f"cannot read {path}: not UTF-8 text")  # pragma: no cover - the decoder found a byte
