r"""Tare: remove the estimate's constant bias, measured while the robot is still and untouched.

With nothing touching the robot the estimate should be zero; what it shows
instead is the model's error (payload, link inertias, friction at rest,
torque-sensor offsets). A tare subtracts the mean estimate
:math:`\bar d = \frac1M\sum_{k \in I}\hat d_k` over an interval :math:`I`
where the robot is still and free, from every sample:
:math:`\hat d_k - \bar d`.

It removes a *constant* bias only. A model error gives a bias that depends on
the pose, :math:`G_{model}(q) - G(q)` at rest (a wrong payload gives a
gravity error that changes as the arm moves), plus inertial errors in motion;
a tare taken in one pose leaves the bias of every other pose. That needs the
model itself corrected (:func:`nldob.identify_dynamics`).

``"auto"`` takes the first interval of at least :data:`MIN_STILL_SECONDS`
where the robot is still: every joint's speed, averaged over
:data:`SMOOTHING_SECONDS` (which averages out the one-count flicker of a
still encoder's differenced velocity), below ``speed``. The interval must
start after ``settle`` seconds, so that the observer's start-up transient
(it starts from zero) is not averaged in: five time constants of the
observer's slowest direction, :math:`5/(2\pi f)` for a bandwidth
:math:`f`, is enough for a 0.7 % residue.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from nldob import _checks
from nldob.exceptions import DimensionError, InvalidParameterError, LogFormatError
from nldob.typing import Matrix, Vector

#: Shortest still interval ``"auto"`` accepts [s].
MIN_STILL_SECONDS = 0.5
#: Joint speeds below this are still (rad/s or m/s), after averaging.
DEFAULT_STILL_SPEED = 0.01
#: The unit of a joint speed in messages (revolute joints; prismatic ones in m/s).
SPEED_UNIT = "rad/s (m/s on linear joints)"
#: Length of the moving average of the velocities that decides stillness [s].
SMOOTHING_SECONDS = 0.05
#: A tare interval: ``"auto"`` or ``(t0, t1)`` in seconds.
TareInterval = str | tuple[float, float]


@dataclass(frozen=True)
class Tare:
    """What a tare subtracted, and over which interval.

    Attributes:
        start: First time of the interval [s].
        stop: Last time of the interval [s].
        offset: The mean estimate over the interval, subtracted from every sample (m,).
        samples: Samples in the interval.
        automatic: Whether the interval was found by ``"auto"``.
        peak_speed: The largest joint speed in the interval (averaged as for ``"auto"``).
    """

    start: float
    stop: float
    offset: Vector
    samples: int
    automatic: bool
    peak_speed: float

    def apply(self, values: Any) -> Matrix:
        """``values`` (N, m) minus :attr:`offset`, a new array."""
        array = _checks.samples("values", values, self.offset.shape[0])
        return np.asarray(array - self.offset, dtype=np.float64)

    def describe(self, names: tuple[str, ...] | list[str], units: Sequence[str] = ()) -> str:
        """One line: the interval and the offset subtracted per coordinate, in ``units`` (one per name) if given."""
        how = "found still" if self.automatic else "given"
        shown = units if units else [""] * len(names)
        values = ", ".join(
            f"{name} {value:.4g} {unit}".rstrip()
            for name, value, unit in zip(names, self.offset.tolist(), shown, strict=True)
        )
        return (
            f"tare over t = {self.start:.6g} to {self.stop:.6g} s ({how}, {self.samples} samples, "
            f"peak speed {self.peak_speed:.2g} {SPEED_UNIT}): subtracted {values}"
        )


def parse_interval(text: str) -> TareInterval:
    """A command-line tare: ``"auto"`` or ``"T0:T1"`` (seconds) as ``(T0, T1)``."""
    if text == "auto":
        return "auto"
    match = re.fullmatch(r"\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*", text)
    try:
        interval = (float(match.group(1)), float(match.group(2))) if match else None
    except ValueError:
        interval = None
    if interval is None or not all(math.isfinite(x) for x in interval) or interval[1] <= interval[0]:
        raise InvalidParameterError(f"tare must be 'auto' or T0:T1 in seconds with T0 < T1, got {text!r}")
    return interval


def still_interval(
    t: Any,
    velocity: Any,
    speed: float = DEFAULT_STILL_SPEED,
    min_duration: float = MIN_STILL_SECONDS,
    settle: float = 0.0,
) -> tuple[int, int]:
    """The first run of still samples lasting at least ``min_duration``, as indices ``[first, last]``.

    Args:
        t: Sample times (N,), increasing.
        velocity: Joint velocities (N, n).
        speed: Still means every joint's averaged speed below this.
        min_duration: Shortest run accepted [s].
        settle: The run must start at least this long after ``t[0]`` [s].

    Raises:
        LogFormatError: No such interval (the message gives the longest still run).
    """
    times = _times(t)
    rates = _table("velocity", velocity, len(times))
    limit, length = _checks.positive("speed", speed), _checks.positive("min_duration", min_duration)
    start = times[0] + _nonnegative("settle", settle)
    still = (_smoothed_speed(times, rates) < limit) & (times >= start)
    best = (0.0, 0.0)
    k, n = 0, len(times)
    while k < n:
        if not still[k]:
            k += 1
            continue
        end = k
        while end + 1 < n and still[end + 1]:
            end += 1
        if times[end] - times[k] >= length:
            return k, end
        best = max(best, (float(times[end] - times[k]), float(times[k])))
        k = end + 1
    found = f"the longest lasts {best[0]:.3g} s from t = {best[1]:.6g} s" if best[0] > 0 else "there is none"
    raise LogFormatError(
        f"no still interval of {length:g} s (every joint slower than {limit:g} {SPEED_UNIT} after t = {start:.6g} s): "
        f"{found}; give the interval as T0:T1"
    )


def tare(
    t: Any,
    values: Any,
    velocity: Any,
    interval: TareInterval = "auto",
    speed: float = DEFAULT_STILL_SPEED,
    settle: float = 0.0,
) -> Tare:
    """Measure the tare of ``values`` (an estimate, N x m) over a still interval.

    Args:
        t: Sample times (N,).
        values: The estimate to tare (N, m): external joint torques, or a wrench.
        velocity: Joint velocities (N, n), to find or check stillness.
        interval: ``"auto"`` (see the module docstring) or ``(t0, t1)`` in seconds.
        speed: Still speed for ``"auto"`` (rad/s or m/s).
        settle: For ``"auto"``: the observer's start-up time, skipped [s].

    Returns:
        The tare; ``tare(...).apply(values)`` is the tared estimate.

    Raises:
        LogFormatError: ``"auto"`` found no still interval, or ``(t0, t1)`` holds no sample.
        InvalidParameterError: A malformed interval.
    """
    times = _times(t)
    estimate, rates = _table("values", values, len(times)), _table("velocity", velocity, len(times))
    if isinstance(interval, str):
        if interval != "auto":
            raise InvalidParameterError(f"tare interval must be 'auto' or (t0, t1), got {interval!r}")
        first, last = still_interval(times, rates, speed, MIN_STILL_SECONDS, settle)
    else:
        t0, t1 = (_checks.scalar("tare interval", x) for x in interval)
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise InvalidParameterError(f"tare interval must be finite with t0 < t1, got ({t0}, {t1})")
        inside = np.flatnonzero((times >= t0) & (times <= t1))
        if inside.size == 0:
            raise LogFormatError(
                f"tare interval {t0:g} to {t1:g} s holds no sample (the log spans {times[0]:.6g} to {times[-1]:.6g} s)"
            )
        first, last = int(inside[0]), int(inside[-1])
    chosen = slice(first, last + 1)
    return Tare(
        start=float(times[first]),
        stop=float(times[last]),
        offset=np.mean(estimate[chosen], axis=0),
        samples=last - first + 1,
        automatic=isinstance(interval, str),
        peak_speed=float(_smoothed_speed(times, rates)[chosen].max()),
    )


def _smoothed_speed(t: Vector, velocity: Matrix) -> Vector:
    """Per sample, the largest joint speed after a centred moving average over :data:`SMOOTHING_SECONDS`."""
    step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    width = max(1, round(SMOOTHING_SECONDS / step))
    if width > 1:
        kernel = np.ones(width) / width
        padded = np.pad(velocity, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
        velocity = np.column_stack([np.convolve(column, kernel, mode="valid") for column in padded.T])
    return np.asarray(np.abs(velocity).max(axis=1), dtype=np.float64)


def _times(t: Any) -> Vector:
    """``t`` as a finite, strictly increasing (N,) array with N >= 1."""
    times = _checks.real_array("t", t)
    if times.ndim != 1 or times.size == 0:
        raise DimensionError(f"t has shape {times.shape}, expected (N,) with N >= 1")
    times = _checks.vector("t", times, times.size)
    if (np.diff(times) <= 0).any():
        k = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise InvalidParameterError(
            f"t must increase strictly: t[{k}] = {times[k]!r} follows t[{k - 1}] = {times[k - 1]!r}"
        )
    return times


def _table(name: str, value: Any, n: int) -> Matrix:
    """``value`` as a finite (n, m) array, one row per sample."""
    array = _checks.real_array(name, value)
    if array.ndim != 2 or array.shape[0] != n:
        raise DimensionError(f"{name} has shape {array.shape}, expected ({n}, m): one row per sample of t")
    return _checks.samples(name, array, array.shape[1], n)


def _nonnegative(name: str, value: Any) -> float:
    number = _checks.scalar(name, value)
    if not math.isfinite(number) or number < 0.0:
        raise InvalidParameterError(f"{name} must be a finite number >= 0, got {value!r}")
    return number
