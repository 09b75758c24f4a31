r"""The threshold scale that gives a stated false-alarm rate on contact-free motion.

With the quantile shape :math:`\theta_j(x)` of :mod:`nldob.contact.thresholds`,
the contact-free ratios :math:`m_{jk} = |r_{jk}|/\theta_j(x_k)` of the
calibration logs are fed to the event rules of :mod:`nldob.contact.trigger`
at thresholds :math:`s\,\theta`, i.e. ratios :math:`m/s`; every event found
is a false alarm. :math:`\lambda(s)`, the number of events per minute of
calibration motion, falls with the scale :math:`s`. The scale for a target
rate :math:`\lambda^*`:

- **counted** when the calibration logs are long enough to see the target
  at least :data:`MIN_EVENTS` times (:math:`\lambda^* T \ge 10`, relative
  standard error :math:`\le 1/\sqrt{10}`): the smallest :math:`s` with at
  most :math:`\lambda^* T` events, by bisection on the falling side of
  :math:`\lambda(s)`. The search starts beyond the peak of the count over a
  grid from :data:`LOWEST_SCALE`, and where the false events fill at most
  :data:`MAX_ALARM_FRACTION` of the calibration time: at small scales the
  excursions merge into a few events that last for seconds or minutes, so a
  low count there is no low false-alarm rate;
- **extrapolated** otherwise, by peaks over a threshold (Coles 2001, ch. 4
  and 5.3). An event at scale :math:`s` needs some joint above :math:`s`
  for the minimum duration, i.e. the held ratio
  :math:`H_k = \max_j \min_{i \in (k-n, k]} m_{ji}` above :math:`s`. The
  exceedances of :math:`H` over a base level :math:`u` are declustered by
  runs (a cluster ends after the release time below :math:`u`), :math:`u`
  being the highest level with :data:`TAIL_EVENTS` clusters (or the level
  with the most, at least :data:`MIN_TAIL_EVENTS`). The cluster maxima's
  excesses :math:`P - u` are fitted by a generalized Pareto distribution
  (``scipy.stats.genpareto``, maximum likelihood) with its shape :math:`\xi`
  floored at 0, an exponential tail when the fit says lighter, which errs
  towards fewer false alarms; two clusters closer than the release time at
  scale :math:`s` make one event, which errs the same way:

  .. math::

      \lambda(s) = \lambda(u)\,\Big(1 + \xi\,\frac{s-u}{\sigma}\Big)^{-1/\xi}
      \;\Rightarrow\; s = u + \frac{\sigma}{\xi}\Big(\big(\lambda(u)/\lambda^*\big)^{\xi} - 1\Big)
      \quad (s = u + \sigma \ln(\lambda(u)/\lambda^*) \text{ for } \xi = 0).

The rate is a property of the motion the calibration logs contain; see
docs/contact-events.md for what it does and does not promise.

**Contacts in the calibration.** A contact among the calibration samples
raises the shape and the scale until it, and contacts like it, go unseen.
Each part of the calibration is therefore held against the shape fitted on
the other parts (:func:`calibration_pieces`): each log against the other
logs, or, with a single log, each of :data:`SEGMENTS` equal spans of it
against the spans that are not its neighbours (a contact that straddles a
boundary then stays out of the shape it is held against). A contact-free
part stays near the ratio 1 of the others' quantile; a part that holds
several times the others' thresholds for the minimum duration is said
(:data:`nldob.contact.detector.CALIBRATION_CONTACT`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.stats

from nldob.contact.trigger import Rules, episodes
from nldob.exceptions import InvalidParameterError
from nldob.typing import Matrix, Vector

#: Events the calibration logs must show at the target rate to set the scale by counting.
MIN_EVENTS = 10
#: Events at the base scale of the tail fit.
TAIL_EVENTS = 50
#: Fewest events at the base scale for a tail fit at all.
MIN_TAIL_EVENTS = 10
#: Smallest scale of the grid that finds the peak of the event count (a tenth of the quantile shape).
LOWEST_SCALE = 0.1
#: Largest fraction of the calibration time spent in false events at the chosen scale.
MAX_ALARM_FRACTION = 0.01
#: Spans a single calibration log is cut into to look for a contact in it.
SEGMENTS = 5
#: Fewest samples per span for a single log to be looked at (those of a quantile shape's fit).
MIN_SEGMENT_SAMPLES = 10

#: A part of the calibration samples: the log's index and the rows ``[start, stop)`` of it.
Piece = tuple[int, int, int]


def calibration_pieces(lengths: list[int], settle: int) -> list[tuple[int, int, int, list[Piece]]]:
    """The parts of the calibration held against the others (module docstring), each with its training parts.

    Args:
        lengths: Samples per calibration log.
        settle: Samples at the start of each log left out (the observer settling).

    Returns:
        ``(log, start, stop, training)`` per part: with several logs each whole log against the other
        logs' settled rows; with one log, each of :data:`SEGMENTS` spans of its settled rows against
        the spans that are not next to it (none when a span would hold fewer than
        :data:`MIN_SEGMENT_SAMPLES` samples).
    """
    if len(lengths) > 1:
        return [(k, 0, n, [(i, settle, m) for i, m in enumerate(lengths) if i != k]) for k, n in enumerate(lengths)]
    if lengths[0] - settle < SEGMENTS * MIN_SEGMENT_SAMPLES:
        return []
    edges = np.linspace(settle, lengths[0], SEGMENTS + 1).round().astype(int)
    spans = [(0, int(a), int(b)) for a, b in itertools.pairwise(edges)]
    return [(*span, [spans[i] for i in range(SEGMENTS) if abs(i - k) > 1]) for k, span in enumerate(spans)]


@dataclass(frozen=True)
class RateFit:
    r"""How the scale was chosen for the false-alarm rate.

    Attributes:
        scale: The factor :math:`s` applied to the quantile shape.
        target_per_minute: The false-alarm rate asked for.
        minutes: Calibration motion, minutes.
        events: Events at ``scale`` on the calibration logs.
        method: ``"counted"`` or ``"extrapolated"``.
        base_scale: :math:`u` of the tail fit (``None`` when counted).
        base_events: Events at :math:`u`.
        tail_shape: :math:`\xi` used (after the floor at 0).
        tail_scale: :math:`\sigma` of the excesses.
    """

    scale: float
    target_per_minute: float
    minutes: float
    events: int
    method: str
    base_scale: float | None = None
    base_events: int | None = None
    tail_shape: float | None = None
    tail_scale: float | None = None

    def __str__(self) -> str:
        """One line: the scale and where it came from."""
        seen = f"{self.events} false event(s) in {self.minutes:.3g} min of calibration at this scale"
        if self.method == "counted":
            return f"scale {self.scale:.4g} for {self.target_per_minute:g} false events/min, counted: {seen}"
        return (
            f"scale {self.scale:.4g} for {self.target_per_minute:g} false events/min, extrapolated from "
            f"{self.base_events} events at scale {self.base_scale:.4g} (tail shape {self.tail_shape:.3g}, "
            f"scale {self.tail_scale:.3g}); {seen}"
        )


def false_alarms(ratios: list[Matrix], scale: float, rules: Rules) -> tuple[int, float]:
    """Events of the rules at thresholds ``scale`` times the shape over every log, and the fraction of time in them."""
    found = [episode for m in ratios for episode in episodes(m / scale, rules)]
    samples = sum(len(m) for m in ratios)
    return len(found), sum(e.end - e.start + 1 for e in found) / max(samples, 1)


def held_ratio(ratio: Matrix, rules: Rules) -> Vector:
    r""":math:`H_k = \max_j \min_{i \in (k-n, k]} m_{ji}`, the largest ratio a joint held for the minimum duration."""
    n = rules.min_samples
    held = scipy.ndimage.minimum_filter1d(ratio, size=n, axis=0, origin=(n - 1) // 2, mode="nearest")
    held[: n - 1] = 0.0  # no full window before the first n samples
    return np.asarray(held.max(axis=1))


def cluster_maxima(held: list[Vector], level: float, gap: int) -> Vector:
    """Maxima of the clusters of :math:`H > u` (runs declustering: a cluster ends after ``gap`` samples below)."""
    maxima = []
    for h in held:
        index = np.flatnonzero(h > level)
        if index.size == 0:
            continue
        starts = np.concatenate([[0], np.flatnonzero(np.diff(index) > gap) + 1])
        maxima.append(np.maximum.reduceat(h[index], starts))
    return np.concatenate(maxima) if maxima else np.zeros(0)


def choose_scale(ratios: list[Matrix], minutes: float, target_per_minute: float, rules: Rules) -> RateFit:
    r"""The scale of the thresholds for ``target_per_minute`` false events (see the module docstring).

    Args:
        ratios: Per calibration log, contact-free :math:`|r|/\theta(x)` (N, nv).
        minutes: Their total duration in minutes.
        target_per_minute: The false-alarm rate wanted, events per minute.
        rules: The event rules (their collision factor is not used).

    Raises:
        InvalidParameterError: A rate that is not positive, or logs too short to fit the tail.
    """
    target = float(target_per_minute)
    if not math.isfinite(target) or target <= 0.0:
        raise InvalidParameterError(
            f"the false-alarm rate must be a positive number of events per minute, got {target_per_minute!r}"
        )
    top = 2.0 * max(float(m.max()) for m in ratios) + 1.0

    def count(s: float) -> int:
        return false_alarms(ratios, s, rules)[0]

    # At small scales the excursions merge into few long events: the search starts beyond the peak of the count
    # and where the events take at most MAX_ALARM_FRACTION of the time.
    grid = np.geomspace(LOWEST_SCALE, top, 48)
    alarms = [false_alarms(ratios, float(s), rules) for s in grid]
    peak = int(np.argmax([n for n, _ in alarms]))
    brief = [i for i in range(len(grid)) if all(alarms[j][1] <= MAX_ALARM_FRACTION for j in range(i, len(grid)))]
    first = float(grid[max(peak, brief[0])])

    def smallest_scale(allowed: float) -> float:
        """Smallest s beyond the peak with at most ``allowed`` events, by bisection."""
        if count(first) <= allowed:
            return first
        low, high = first, top
        for _ in range(40):
            middle = math.sqrt(low * high)
            low, high = (low, middle) if count(middle) <= allowed else (middle, high)
            if high / low < 1.0 + 1e-4:
                break
        return high

    allowed = target * minutes
    if allowed >= MIN_EVENTS:
        scale = smallest_scale(math.floor(allowed))
        return RateFit(scale, target, minutes, count(scale), "counted")
    held = [held_ratio(m, rules) for m in ratios]
    levels = np.geomspace(LOWEST_SCALE, top, 96)
    clusters = [len(cluster_maxima(held, float(u), rules.release_samples)) for u in levels]
    enough = [float(u) for u, c in zip(levels, clusters, strict=True) if c >= TAIL_EVENTS]
    base = max(enough) if enough else float(levels[int(np.argmax(clusters))])
    peaks = cluster_maxima(held, base, rules.release_samples)
    if len(peaks) < MIN_TAIL_EVENTS:
        raise InvalidParameterError(
            f"the calibration logs ({minutes:.3g} min) show at most {len(peaks)} separate excursions of the "
            f"contact-free residual: too few to extrapolate to {target:g} false events/min; record more "
            "contact-free motion"
        )
    excess = peaks - base
    shape, _, sigma = scipy.stats.genpareto.fit(excess, floc=0.0)
    if shape <= 0.0:
        shape, sigma = 0.0, float(np.mean(excess))
    base_rate = len(peaks) / minutes
    if shape == 0.0:
        scale = base + sigma * math.log(base_rate / target)
    else:
        scale = base + sigma / shape * ((base_rate / target) ** shape - 1.0)
    scale = max(scale, first)
    return RateFit(scale, target, minutes, count(scale), "extrapolated", base, len(peaks), float(shape), float(sigma))
