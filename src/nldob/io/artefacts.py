r"""Logger artefacts of real recordings: repeated states and stamps jittered around a robot clock.

A robot controller samples its state on its own clock (1 kHz for a Franka
Panda); a logger (a ROS node) reads that state and stamps it with its *own*
time. Two artefacts follow, and :class:`~nldob.io.chunks.LogChunks` undoes
both, for every reader and every caller, in its one scan of the log:

**Repeated states.** The logger reads the same state twice (the controller
had not published a new one yet) and writes it under a new stamp. A row is a
*repeat* when every channel the file has for the robot's joints -- positions,
the logged velocities (if any), efforts -- is bit-equal to the previous row's,
its stamp aside. Only the channels in the file count: with velocities derived
from positions, a repeated position is a repeat only if the efforts repeat too
(a joint that merely stands still, while its measured torque moves, is not).
A run of more than :data:`MAX_REPEAT_RUN` equal rows is a robot (or a
simulation) at rest, not a logger reading one state again and again, and is
kept. Repeats are dropped, rows of later chunks too, and counted in the log's
notes (:func:`repeat_note`); the first row of a run is kept, with its stamp.

**A jittered robot clock** (``clock="auto"``, the default). With :math:`\Delta`
the median step, each step is rounded to whole ticks,
:math:`n_k = n_{k-1} + \mathrm{round}((t_k - t_{k-1}) / \Delta)` (:math:`n_0 = 0`),
and the line :math:`t_k \approx a + b\,n_k` fitted by least squares (so the
tick :math:`b` is not the median's noisy estimate: over :math:`10^4` ticks a
median off by :math:`10^{-6}` s would drift by 10 ticks). The stamps are a tick
clock with jitter when

- every step is at least one tick (:math:`n_k` strictly increasing),
- every stamp lies within :data:`TICK_JITTER` of a tick of its line,
  :math:`|t_k - a - b\,n_k| \le 0.3\,b`, and the tick found again from the
  line, :math:`\mathrm{round}((t_k - a)/b)`, is :math:`n_k`,
- some stamp is off its tick by more than :data:`CLEAN_JITTER` (otherwise the
  stamps are a clean clock already, and left alone), and the log has at least
  :data:`MIN_TICK_SAMPLES` samples.

Then the times are rebuilt as :math:`t_k = a + b\,n_k` (from each stamp alone:
:math:`a + b\,\mathrm{round}((t_k - a)/b)`, so a log read by chunks gets the
very floats of a log read whole), whole-tick dropouts (:math:`n_k` jumping by
more than one) kept as gaps, and the notes say so (:meth:`TickClock.note`).
Stamps of another kind (irregular sampling, a drifting logger) are left as
they are. ``clock="logged"`` keeps the stamps always; ``clock="uniform"``
replaces them by :math:`t_0 + k\,\Delta` (dropouts lost: only for a log known
to have none).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from nldob.exceptions import InvalidParameterError, LogFormatError
from nldob.io.log import JointLog
from nldob.typing import Matrix, Vector

#: How a log's stamps become its times: rebuilt where they are a jittered tick clock, as logged, or uniform.
Clock = Literal["auto", "logged", "uniform"]
CLOCKS: tuple[Clock, ...] = ("auto", "logged", "uniform")
#: The most equal rows in a run that are one state read again (by a logger a little faster than the robot,
#: or over a short stall); a longer run is a robot (or a simulation) at rest, and is kept.
MAX_REPEAT_RUN = 3
#: The largest distance of a stamp from its tick, in ticks, for the stamps to be a jittered tick clock.
TICK_JITTER = 0.3
#: Stamps within this many ticks of their ticks are a clean clock already (nothing to rebuild).
CLEAN_JITTER = 1e-6
#: The fewest samples from which a tick clock is detected.
MIN_TICK_SAMPLES = 16


def check_clock(clock: str) -> Clock:
    """``clock`` if it is one of :data:`CLOCKS`; else raise a one-line error naming it."""
    if clock not in CLOCKS:
        raise InvalidParameterError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
    return clock


class RepeatFinder:
    """The repeated rows of a log given chunk by chunk (see the module docstring), as raw row indices.

    :meth:`push` each chunk's channels in order; :meth:`finish` returns the sorted indices of the rows
    to drop. Memory: the last row, and the indices of the rows dropped.
    """

    def __init__(self) -> None:
        """Start at the log's first row."""
        self._last: Vector | None = None
        self._run_start = 0  # first row of the current run of equal rows
        self._rows = 0
        self._dropped: list[npt.NDArray[np.int64]] = []

    def push(self, channels: Matrix) -> None:
        """The next chunk's channels, (m, c): every column that counts, side by side."""
        m = channels.shape[0]
        if m == 0:
            return
        rows = channels if self._last is None else np.vstack([self._last, channels])
        bits = np.ascontiguousarray(rows, dtype=np.float64).view(np.uint64)  # bit-equal: -0.0 is not 0.0
        changed = np.any(bits[1:] != bits[:-1], axis=1)
        new = np.concatenate([[False], changed]) if self._last is None else changed  # row k starts a run
        starts = self._rows + np.flatnonzero(new).astype(np.int64)  # global rows that start a new run
        if starts.size:
            begins = np.concatenate([[self._run_start], starts[:-1]]).astype(np.int64)
            self._drop(begins, starts)
            self._run_start = int(starts[-1])
        self._rows += m
        self._last = channels[-1].copy()

    def finish(self) -> npt.NDArray[np.int64]:
        """The sorted raw indices of the repeated rows (the last run closed at the log's end)."""
        self._drop(np.array([self._run_start], dtype=np.int64), np.array([self._rows], dtype=np.int64))
        self._run_start = self._rows
        return np.concatenate([np.empty(0, dtype=np.int64), *self._dropped])

    def _drop(self, begins: npt.NDArray[np.int64], ends: npt.NDArray[np.int64]) -> None:
        """Rows after the first of each run ``begins[i] .. ends[i] - 1`` short enough to be repeats."""
        lengths = ends - begins
        short = (lengths >= 2) & (lengths <= MAX_REPEAT_RUN)
        if not short.any():
            return
        first, extra = begins[short] + 1, lengths[short] - 1
        offsets = np.arange(int(extra.sum()), dtype=np.int64) - np.repeat(np.cumsum(extra) - extra, extra)
        self._dropped.append(np.repeat(first, extra) + offsets)


def kept_to_raw(dropped: npt.NDArray[np.int64], kept: int) -> int:
    """The raw row index of kept row ``kept`` (the rows ``dropped``, sorted, removed from the log)."""
    shifted = dropped - np.arange(dropped.size, dtype=np.int64)  # kept rows before each dropped one
    return kept + int(np.searchsorted(shifted, kept, side="right"))


def without(dropped: npt.NDArray[np.int64], offset: int, m: int) -> tuple[int, npt.NDArray[np.intp]]:
    """Of raw rows ``offset .. offset + m - 1``: the kept index of the first kept one, and the kept rows (local)."""
    a, b = np.searchsorted(dropped, [offset, offset + m])
    keep = np.ones(m, dtype=bool)
    keep[dropped[a:b] - offset] = False
    return offset - int(a), np.flatnonzero(keep)


def repeat_note(dropped: int, rows: int, first: str) -> list[str]:
    """The note of a log whose ``dropped`` of ``rows`` rows were repeats (none: no note)."""
    if not dropped:
        return []
    return [
        f"dropped {dropped} repeated rows of {rows} ({100.0 * dropped / rows:.2g} %; the first at {first}): "
        "every channel bit-equal to the previous row's under a new stamp (a state the logger read twice)"
    ]


@dataclass(frozen=True)
class TickClock:
    r"""A robot clock under jittered stamps: :math:`t = \mathrm{origin} + a + b\,n` (see the module docstring).

    Attributes:
        origin: The first stamp in seconds (the line is fitted to the stamps measured from it).
        intercept: :math:`a` [s], from ``origin``.
        tick: :math:`b` [s].
        jitter: The largest distance of a stamp from its tick [ticks].
        rms: The stamps' RMS distance from their ticks [ticks].
        dropouts: Steps of more than one tick (kept as gaps).
        samples: The log's samples.
    """

    origin: float
    intercept: float
    tick: float
    jitter: float
    rms: float
    dropouts: int
    samples: int

    def __call__(self, t: Vector) -> Vector:
        """The rebuilt times of stamps ``t`` [s], each from its own stamp (chunks give the same floats)."""
        x = np.asarray(t, dtype=np.float64) - self.origin
        ticks = np.rint((x - self.intercept) / self.tick)
        return np.ascontiguousarray(self.origin + (self.intercept + self.tick * ticks))

    def note(self) -> str:
        """What was rebuilt, for the log's notes."""
        return (
            f"clock rebuilt: the stamps jitter around a {self.tick * 1e3:.4g} ms tick (at most {self.jitter:.2f} "
            f"tick off, RMS {self.rms:.2f}); times set to the ticks, t = t0 + n*{self.tick * 1e3:.4g} ms, "
            f"{self.dropouts} dropout(s) of whole ticks kept; clock='logged' (--clock logged) keeps the stamps"
        )


@dataclass(frozen=True)
class UniformClock:
    r"""Times :math:`t_0 + k\,\Delta` by row, the stamps ignored (``clock="uniform"``).

    Attributes:
        start: :math:`t_0` [s], the first stamp.
        step: :math:`\Delta` [s], the median step.
    """

    start: float
    step: float

    def rows(self, offset: int, m: int) -> Vector:
        """The times of rows ``offset .. offset + m - 1``."""
        return np.ascontiguousarray(self.start + self.step * np.arange(offset, offset + m, dtype=np.float64))

    def note(self) -> str:
        """What was done, for the log's notes."""
        return (
            f"clock='uniform': the stamps replaced by t0 + k*{self.step * 1e3:.4g} ms (the median step); "
            "dropouts in the log are no longer gaps"
        )


def tick_clock(blocks: Callable[[], Iterator[Vector]], median_step: float | None) -> TickClock | None:
    """The tick clock under stamps given block by block (two passes), or ``None`` if they are not of that kind.

    Args:
        blocks: A function that yields the stamps [s], in order, block by block (called twice).
        median_step: The median step of the stamps (``None``: one sample).
    """
    if median_step is None or not median_step > 0.0:
        return None
    fit, origin = _Fit(), None
    for first, x, n in _ticks(blocks(), median_step):
        if n is None:
            return None
        origin = first
        fit.add(n, x)
    if origin is None or fit.count < MIN_TICK_SAMPLES:
        return None
    intercept, tick = fit.line()
    if not tick > 0.0:
        return None
    worst, square, dropouts, last = 0.0, 0.0, 0, None
    for _, x, n in _ticks(blocks(), median_step):
        if n is None:  # pragma: no cover - the first pass saw the same steps
            return None
        found = (x - intercept) / tick
        if not np.array_equal(np.rint(found), n):
            return None
        worst = max(worst, float(np.max(np.abs(found - n))))
        square += float(np.sum((found - n) ** 2))
        dropouts += int(np.count_nonzero(np.diff(n if last is None else np.concatenate([[last], n])) > 1))
        last = float(n[-1])
    if worst > TICK_JITTER or worst <= CLEAN_JITTER:
        return None
    return TickClock(origin, intercept, tick, worst, math.sqrt(square / fit.count), dropouts, fit.count)


def _ticks(blocks: Iterator[Vector], step: float) -> Iterator[tuple[float, Vector, Vector | None]]:
    """(first stamp, stamps from it, ticks ``n_k`` by rounded steps) block by block; ``None`` ticks: a step < 1 tick."""
    origin: float | None = None
    last_x, last_n = 0.0, 0.0
    for t in blocks:
        if t.size == 0:
            continue
        if origin is None:
            origin = float(t[0])
            x = np.asarray(t, dtype=np.float64) - origin
            rounded = np.rint(np.diff(x) / step)
            n = np.concatenate([[0.0], np.cumsum(rounded)])
        else:
            x = np.asarray(t, dtype=np.float64) - origin
            rounded = np.rint(np.diff(np.concatenate([[last_x], x])) / step)
            n = last_n + np.cumsum(rounded)
        if rounded.size and float(rounded.min()) < 1.0:
            yield origin, x, None
            return
        last_x, last_n = float(x[-1]), float(n[-1])
        yield origin, x, n


class _Fit:
    """Least squares of the line x = a + b n over blocks (means and co-moments combined as Chan et al.)."""

    def __init__(self) -> None:
        self.count = 0
        self._mean_n = self._mean_x = self._snn = self._snx = 0.0

    def add(self, n: Vector, x: Vector) -> None:
        m = n.size
        mean_n, mean_x = float(n.mean()), float(x.mean())
        snn, snx = float(np.sum((n - mean_n) ** 2)), float(np.sum((n - mean_n) * (x - mean_x)))
        total = self.count + m
        dn, dx = mean_n - self._mean_n, mean_x - self._mean_x
        self._snn += snn + dn * dn * self.count * m / total
        self._snx += snx + dn * dx * self.count * m / total
        self._mean_n += dn * m / total
        self._mean_x += dx * m / total
        self.count = total

    def line(self) -> tuple[float, float]:
        """(a, b); b = 0 for fewer than two distinct n."""
        tick = self._snx / self._snn if self._snn > 0.0 else 0.0
        return self._mean_x - tick * self._mean_n, tick


class ChannelRange:
    """The smallest and largest value of each joint's position and effort over a log given chunk by chunk.

    A channel whose values are all equal is *dead or frozen*: a torque channel that is constant (all
    zeros: not wired, or not logged) or a position that never moves. An observer can still run on such
    a log (a passive joint's torque is zero), but a fit cannot identify anything of that joint:
    :func:`frozen_channels` names them, the readers warn of them, and the fits refuse them
    (:func:`check_live_channels`). A log in which no joint moves at all is a robot at rest, left to
    the fits' own refusal (no motion).
    """

    def __init__(self) -> None:
        """No values yet."""
        self._low: dict[str, Vector] = {}
        self._high: dict[str, Vector] = {}

    def push(self, **channels: Matrix) -> None:
        """The next chunk's channels by name (``position=..., effort=...``), (m, n) each."""
        for name, values in channels.items():
            if values.shape[0] == 0:
                continue
            low, high = values.min(axis=0), values.max(axis=0)
            if name in self._low:
                low, high = np.minimum(self._low[name], low), np.maximum(self._high[name], high)
            self._low[name], self._high[name] = low, high

    def frozen(self, joint_names: tuple[str, ...]) -> list[tuple[str, str, float]]:
        """(joint, channel, its one value) of every constant channel, joint by joint.

        A log in which no joint moves is a robot at rest, not a dead channel: nothing is returned
        (the fits refuse it for its want of motion, in their own words).
        """
        if "position" in self._low and bool(np.all(self._low["position"] == self._high["position"])):
            return []
        found = []
        for j, joint in enumerate(joint_names):
            for name in self._low:
                if self._low[name][j] == self._high[name][j]:
                    found.append((joint, name, float(self._low[name][j])))
        return found


def frozen_channels(log: JointLog) -> list[tuple[str, str, float]]:
    """(joint, channel, value) of the log's constant position and effort channels (see :class:`ChannelRange`)."""
    ranges = ChannelRange()
    ranges.push(position=log.position, effort=log.effort)
    return ranges.frozen(log.joint_names)


def frozen_warning(source: str, frozen: list[tuple[str, str, float]]) -> str | None:
    """The one-line warning of a log's dead or frozen channels (``None``: none)."""
    if not frozen:
        return None
    listed = ", ".join(f"{channel} of {joint!r} (always {value:.6g})" for joint, channel, value in frozen)
    return f"{source}: dead or frozen channels: {listed}; the fits (identify, identify-friction) refuse them"


def check_live_channels(log: JointLog, fit: str) -> None:
    """Raise :class:`~nldob.exceptions.LogFormatError` naming the first dead or frozen channel, for a fit."""
    frozen = frozen_channels(log)
    if frozen:
        joint, channel, value = frozen[0]
        more = f" (and {len(frozen) - 1} more)" if len(frozen) > 1 else ""
        raise LogFormatError(
            f"{log.source}: joint {joint!r}: {channel} is {value:.6g} in every sample{more}: {fit} cannot fit a "
            "dead or frozen channel; log the joint moving, with its torque"
        )
