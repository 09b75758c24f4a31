r"""Time-parallel estimation of one long log: segments started a warm-up interval early, and the error bound.

Two runs of the same observer over the same samples that differ only in their
state at a sample :math:`w` differ afterwards by :math:`\delta_k`, which the
observer's own recursion contracts: the inputs cancel, and what is left is
the error dynamics of the discretization with the inertia of each step,

.. math::

    \text{NDOB backward Euler: } \delta_k = D (D + c\Delta t_k I)^{-1} \delta_{k-1}, \qquad
    \text{exact: } \delta_k = e^{-c\Delta t_k D^{-1}} \delta_{k-1}, \qquad
    \text{Euler: } \delta_k = (I - c\Delta t_k D^{-1}) \delta_{k-1},

with :math:`D` the inertia where the step takes its terms (the midpoint of the
step; the previous sample for Euler), and for the momentum observer
:math:`\delta_{k,j} = (1 - g_j)\,\delta_{k-1,j}` with :math:`1 - g = e^{-K\Delta t}`,
:math:`1/(1 + K\Delta t)` or :math:`1 - K\Delta t`. Each matrix is symmetric in
:math:`D`'s eigenvectors, so :math:`\|\delta_k\|_2 \le \rho_k \|\delta_{k-1}\|_2` with
:math:`\rho_k` = :math:`\lambda_{\max}/(\lambda_{\max} + c\Delta t_k)`,
:math:`e^{-c\Delta t_k/\lambda_{\max}}`,
:math:`\max(|1 - c\Delta t_k/\lambda_{\max}|, |1 - c\Delta t_k/\lambda_{\min}|)`,
or :math:`\max_j (1 - g_j)` (:func:`contraction`). In continuous time this is
the rate :math:`c/\lambda_{\max}` of the NDOB (:math:`K` of the momentum
observer); saturating the output does not enter (the internal estimate is not
clipped, and clipping is 1-Lipschitz).

A segment :math:`[s_i, s_{i+1})` is estimated from :math:`w_i`, the last sample
at least a warm-up :math:`T` before :math:`s_i`, starting from zero, so its
deviation from the sequential run is at most

.. math::

    \beta_i = \Big(\prod_{k=w_i+1}^{s_i} \rho_k\Big)\,\|\hat d^{\,\rm seq}_{w_i}\|_2
    \le B_i\,\big(\|\hat d_{w_i}\|_2 + \beta_{j}\big)

at every sample of the segment (the factors are at most 1), where the product
:math:`B_i` is evaluated on the segment's actual warm-up samples (eigenvalues
of :math:`D` at each step's configuration) and :math:`\hat d_{w_i}` is the
stitched estimate at :math:`w_i`, which lies in an earlier segment :math:`j`
(whose own bound :math:`\beta_j` covers it); :math:`\beta_0 = 0`, and
:math:`\beta_i = 0` when the warm-up reaches back to the first sample.

The warm-up is chosen from a relative tolerance :math:`\varepsilon` as
:math:`T = \ln(1/\varepsilon)/r` with the per-second rate
:math:`r = -\ln\rho/\Delta t` at the median step and the inertia's eigenvalue
range over the workspace (:func:`nldob.inertia_eigenvalue_range`, sampled
configurations), so that :math:`B_i \approx \varepsilon`; the reported
:math:`\beta_i` uses the log's own configurations, and is what holds.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from nldob.bandwidth import inertia_eigenvalue_range
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.observers import MomentumObserver, NonlinearDisturbanceObserver, Observer
from nldob.typing import Matrix, Vector

#: The observers a log can be estimated in segments with: those whose error contraction
#: :func:`contraction` knows (the others' have no such bound, and a segmented run is refused).
SEGMENTED: tuple[str, ...] = ("ndob", "momentum")


@dataclass(frozen=True)
class WarmUp:
    """The warm-up interval chosen for a tolerance.

    Attributes:
        seconds: The interval T.
        rate: The guaranteed contraction rate r at the median step [1/s].
        tolerance: The relative tolerance asked for, e^(-r T).
        inertia_range: (lambda_min, lambda_max) of D(q) over the sampled workspace (NDOB), or ``None``.
    """

    seconds: float
    rate: float
    tolerance: float
    inertia_range: tuple[float, float] | None


@dataclass(frozen=True)
class Segment:
    """Rows ``start .. stop - 1`` of the stitched estimate, estimated from row ``first`` (the warm-up's start).

    Attributes:
        index: The segment's number, from 0.
        first: Row where its observer starts (from zero).
        start: Its first output row.
        stop: The row after its last.
    """

    index: int
    first: int
    start: int
    stop: int


def contraction(observer: Observer, dt: float, inertia: tuple[float, float] | None) -> float:
    """The factor rho of one step of length ``dt`` (see the module docstring).

    Args:
        observer: The observer (its type, gain and discretization).
        dt: The step.
        inertia: (lambda_min, lambda_max) of D where the step takes its terms (NDOB only).
    """
    if isinstance(observer, MomentumObserver):
        kdt = observer.gain * dt
        factor = {"exact": np.exp(-kdt), "backward_euler": 1.0 / (1.0 + kdt), "euler": np.abs(1.0 - kdt)}
        return float(np.max(factor[observer.discretization]))
    if not isinstance(observer, NonlinearDisturbanceObserver) or inertia is None:
        raise InvalidParameterError(f"no contraction factor for {observer!r}")
    smallest, largest = inertia
    alpha = observer.gain * dt
    if observer.discretization == "backward_euler":
        return largest / (largest + alpha)
    if observer.discretization == "exact":
        return math.exp(-alpha / largest)
    return max(abs(1.0 - alpha / largest), abs(1.0 - alpha / smallest))


def warm_up(robot: RobotModel, observer: Observer, dt: float, tolerance: float) -> WarmUp:
    """The warm-up T = ln(1/tolerance)/r at the step ``dt`` (the log's median).

    Raises:
        InvalidParameterError: ``tolerance`` not in (0, 1), or an observer that does not contract at ``dt``.
    """
    if not 0.0 < tolerance < 1.0:
        raise InvalidParameterError(f"tolerance must be in (0, 1), got {tolerance!r}")
    inertia = inertia_eigenvalue_range(robot) if isinstance(observer, NonlinearDisturbanceObserver) else None
    rho = contraction(observer, dt, inertia)
    if not rho < 1.0:
        raise InvalidParameterError(
            f"{observer!r} does not forget its initial state at dt = {dt:g} s (factor {rho:.4g} per step): "
            "time-parallel segments need a stable, contracting discretization"
        )
    rate = -math.log(rho) / dt
    return WarmUp(math.log(1.0 / tolerance) / rate, rate, tolerance, inertia)


class Times(Protocol):
    """What :func:`plan` needs of a log: its times, block by block (a ``LogSource`` or a reader's ``LogChunks``)."""

    def times(self) -> Iterator[Vector]:
        """The times, block by block."""


def plan(log: Times, samples: int, count: int, warmup: float) -> list[Segment]:
    """``count`` segments of about equal length (fewer if the log is shorter), each with its warm-up start.

    Reads the log's times twice (the segments' start times, then the warm-up starts).
    """
    if count < 1:
        raise InvalidParameterError(f"segments must be at least 1, got {count}")
    count = min(count, samples)
    starts = [i * samples // count for i in range(count)]
    start_times = _times_at(log.times(), starts)
    targets = [t - warmup for t in start_times]
    firsts = [0] + [max(row, 0) for row in _last_at_or_before(log.times(), targets[1:])]
    stops = [*starts[1:], samples]
    return [Segment(i, firsts[i], starts[i], stops[i]) for i in range(count)]


def step_factor(observer: Observer, robot: RobotModel, q_before: Vector, q_after: Vector, dt: float) -> float:
    """The factor of the step from ``q_before`` to ``q_after`` (joint angles), D where the observer takes it."""
    if not isinstance(observer, NonlinearDisturbanceObserver):
        return contraction(observer, dt, None)
    before, after = robot.configuration(q_before), robot.configuration(q_after)
    if observer.discretization == "euler":
        where = before
    elif robot.nq == robot.nv:  # the observer's midpoint: the mean, or the geodesic one for (cos, sin) and quaternions
        where = 0.5 * (before + after)
    else:
        where = np.asarray(pin.interpolate(robot.model, before, after, 0.5))
    eigenvalues = np.linalg.eigvalsh(robot.inertia(where))
    return contraction(observer, dt, (float(eigenvalues[0]), float(eigenvalues[-1])))


def warm_up_factor(observer: Observer, robot: RobotModel, t: Vector, position: Matrix) -> float:
    """The product B of the step factors over consecutive samples (t, position) of a warm-up."""
    product = 1.0
    for k in range(1, len(t)):
        product *= step_factor(observer, robot, position[k - 1], position[k], float(t[k] - t[k - 1]))
    return product


def bounds(segments: list[Segment], factors: list[float], norms: list[float]) -> list[float]:
    r"""The bound beta_i of each segment: B_i (||d̂ at w_i|| + beta of the segment holding w_i); beta_0 = 0.

    Args:
        segments: The plan.
        factors: B_i per segment (any value for segment 0 and for w_i = 0).
        norms: the 2-norm of the stitched estimate at each segment's w_i (any value for segment 0).
    """
    out: list[float] = []
    for segment, factor, norm in zip(segments, factors, norms, strict=True):
        if segment.first == 0:
            out.append(0.0)
            continue
        holder = max(i for i, other in enumerate(segments[: segment.index]) if other.start <= segment.first)
        out.append(factor * (norm + out[holder]))
    return out


def _times_at(blocks: Iterator[Vector], rows: list[int]) -> list[float]:
    found: list[float] = []
    offset = 0
    for t in blocks:
        found += [float(t[row - offset]) for row in rows[len(found) :] if row < offset + len(t)]
        offset += len(t)
    return found


def _last_at_or_before(blocks: Iterator[Vector], targets: list[float]) -> list[int]:
    """For each target time, the last row whose time is at most the target (-1 if none)."""
    rows = [-1] * len(targets)
    offset = 0
    for t in blocks:
        for i, target in enumerate(targets):
            below = int(np.searchsorted(t, target, side="right"))
            if below:
                rows[i] = offset + below - 1
        offset += len(t)
    return rows
