r"""The peaks of an estimate, gathered chunk by chunk, and the text a command prints about them.

:class:`Peaks` takes the rows of an estimate in any number of consecutive
pieces (the whole :class:`~nldob.estimation.pipeline.Estimate` at once, or the
chunks of :func:`nldob.streaming.stream_estimate`) and keeps what
:func:`describe` reports (:func:`nldob.estimation.output.summary` of either):
per joint the largest :math:`|\hat d_j|` and
:math:`\sum_k \hat d_{j,k}^2` (kept divided by the square of the peak, so that the RMS of any
finite estimate is finite), and at the frame the sample of the largest
force component :math:`\max_i |f_i|`, overall and over the samples whose
wrench was not damped, both over the force axes the joints observe at each
sample (:attr:`nldob.wrench.WrenchResult.observable`, where known; a sample
with none is left out): a component along a direction no joint feels is not a
measured force, and the samples with such an axis are counted. A tie keeps the earliest sample, as ``numpy.argmax``
does, so the pieces give the whole log's answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nldob.typing import Mask, Matrix, Vector


@dataclass(frozen=True)
class ForceAt:
    """A force value and the sample it is at.

    Attributes:
        value: The largest absolute force component there [N].
        t: The sample's time.
        damped: Whether the wrench's damped least squares was active there (``None``: not known).
        sigma_min: The frame Jacobian's smallest singular value there (``None``: not known).
    """

    value: float
    t: float
    damped: bool | None
    sigma_min: float | None


@dataclass
class Peaks:
    """The running peaks of an estimate (see the module docstring).

    Attributes:
        joint_names: One per estimated joint.
        units: The unit of each joint's effort, or ``()`` when not known.
        frame: The wrench's frame, or ``None``.
        samples: Rows taken so far.
        start: First sample time (NaN before any row).
        end: Last sample time (NaN before any row).
        peak: Largest absolute estimate per joint.
        squares: Sum of the squared estimates per joint, each divided by the square of ``peak``
            (so that it never overflows: :func:`accumulate_squares`).
        force: The largest force component and its sample (``None`` without a frame or rows).
        undamped: The same over the samples not damped (``None`` if none yet, or not known).
        damped: Samples whose wrench was damped.
        flagged: Whether the damped samples are known (a wrench came with ``singular`` and ``sigma_min``).
        unobserved: Samples with a force axis the joints do not observe (left out of ``force`` and ``undamped``).
    """

    joint_names: tuple[str, ...]
    units: tuple[str, ...] = ()
    frame: str | None = None
    samples: int = 0
    start: float = float("nan")
    end: float = float("nan")
    peak: Vector = field(default_factory=lambda: np.zeros(0))
    squares: Vector = field(default_factory=lambda: np.zeros(0))
    force: ForceAt | None = None
    undamped: ForceAt | None = None
    damped: int = 0
    flagged: bool = True
    unobserved: int = 0

    def __post_init__(self) -> None:
        """Zero peaks, one per joint."""
        if self.peak.size == 0:
            self.peak, self.squares = np.zeros(len(self.joint_names)), np.zeros(len(self.joint_names))

    @property
    def rms(self) -> Vector:
        """Root mean square of the estimate per joint (finite whenever the estimate is)."""
        return root_mean_square(self.peak, self.squares, self.samples)

    def add(
        self,
        t: Vector,
        external_effort: Matrix,
        wrench: Matrix | None = None,
        singular: Mask | None = None,
        sigma_min: Vector | None = None,
        observable: Mask | None = None,
    ) -> None:
        """Take the next rows: times (m,), estimates (m, nv) and, with a frame, wrenches (m, 6) and flags (m,).

        ``observable`` (m, 6), where known, leaves the unobservable force axes out of the peaks.
        """
        if len(t) == 0:
            return
        if self.samples == 0:
            self.start = float(t[0])
        self.end = float(t[-1])
        self.samples += len(t)
        self.peak, self.squares = accumulate_squares(self.peak, self.squares, external_effort)
        if wrench is None:
            return
        axes = np.ones((len(t), 3), dtype=bool) if observable is None else np.asarray(observable, dtype=bool)[:, :3]
        force = np.where(axes, np.abs(wrench[:, :3]), 0.0).max(axis=1)  # over the observable force axes only
        flags = None if singular is None or sigma_min is None else (np.asarray(singular, dtype=bool), sigma_min)
        self.flagged = self.flagged and flags is not None
        seen = axes.any(axis=1)
        self.unobserved += int((~axes.all(axis=1)).sum())

        def at(k: int) -> ForceAt:
            if flags is None:
                return ForceAt(float(force[k]), float(t[k]), None, None)
            return ForceAt(float(force[k]), float(t[k]), bool(flags[0][k]), float(flags[1][k]))

        def peak(rows: np.ndarray) -> ForceAt | None:
            return at(int(rows[np.argmax(force[rows])])) if rows.size else None

        found = peak(np.flatnonzero(seen))
        if found is not None:
            self.force = _larger(self.force, found)
        if flags is not None:
            self.damped += int(flags[0].sum())
            undamped = peak(np.flatnonzero(~flags[0] & seen))
            if undamped is not None:
                self.undamped = _larger(self.undamped, undamped)


def accumulate_squares(peak: Vector, scaled: Vector, values: Matrix) -> tuple[Vector, Vector]:
    r"""The running peak and scaled sum of squares per column after the rows ``values``.

    With :math:`P` the largest absolute value so far, ``scaled`` is :math:`\sum_k (d_k / P)^2` (0 where
    :math:`P = 0`); every term is at most 1, so it is finite for any finite values, where the plain sum of
    squares of a 1e200 estimate overflows (the scaling of LAPACK's ``dnrm2``).
    """
    new = np.maximum(peak, np.abs(values).max(axis=0))
    safe = np.where(new > 0.0, new, 1.0)
    return new, scaled * (peak / safe) ** 2 + ((values / safe) ** 2).sum(axis=0)


def root_mean_square(peak: Vector, scaled: Vector, samples: int) -> Vector:
    r"""The RMS per column from :func:`accumulate_squares`' figures: :math:`P \sqrt{\text{scaled} / N}`."""
    return np.asarray(peak * np.sqrt(scaled / samples), dtype=np.float64)


def combine_squares(peaks: Matrix, scaled: Matrix) -> tuple[Vector, Vector]:
    """One peak and scaled sum of squares per column from those of parts (one row per part)."""
    peak = np.max(peaks, axis=0)
    safe = np.where(peak > 0.0, peak, 1.0)
    return peak, np.sum(scaled * (peaks / safe) ** 2, axis=0)


def _larger(before: ForceAt | None, new: ForceAt) -> ForceAt:
    """The larger of two peaks, the earlier one on a tie."""
    return new if before is None or new.value > before.value else before


def describe(peaks: Peaks) -> str:
    r"""Lines for a command's output: the peak external effort per joint and, with a frame, the peak force.

    Force axes the joints do not observe are left out of the peak force, and the samples with one counted. The peak
    force comes with the smallest singular value :math:`\sigma_{\min}` of the frame's Jacobian at
    that sample and what it means: a damped value (the damped least squares was active), or a force in
    which 1 N m of joint torque reads as up to :math:`1/\sigma_{\min}` N (:math:`\|\hat w\| \le
    \|\hat d\| / \sigma_{\min}`, since every gain :math:`\sigma_i/(\sigma_i^2+\lambda^2)` is at most
    that), so that an amplified value near a singularity is not quoted as a measured force.
    """
    units = peaks.units or ("",) * len(peaks.joint_names)
    lines = [f"{peaks.samples} samples, {peaks.end - peaks.start:.3f} s; peak |external effort| per joint:"]
    for name, value, unit in zip(peaks.joint_names, peaks.peak, units, strict=True):
        lines.append(f"  {name}: {value:.4g}{' ' + unit if unit else ''}")
    if peaks.frame is None:
        return "\n".join(lines)
    if peaks.unobserved:
        lines.append(
            f"  {peaks.unobserved} of {peaks.samples} samples have a force axis the joints do not observe at "
            f"{peaks.frame} (columns observable.fx|fy|fz): it is not a measurement and is left out of the peak force"
        )
    if peaks.force is None:
        if peaks.unobserved:
            lines.append(f"  no sample's force at {peaks.frame} is observable: no peak force is reported")
        return "\n".join(lines)
    where = f"peak |force component| at {peaks.frame}"
    if not peaks.flagged:
        return "\n".join([*lines, f"  {where}: {peaks.force.value:.4g} N"])

    def at(force: ForceAt) -> str:
        value = f"{force.value:.4g} N at t = {force.t:.4g} s"
        sigma = float("nan") if force.sigma_min is None else force.sigma_min
        if force.damped:
            return f"{value}, a DAMPED value, not a measured force (sigma_min {sigma:.3g}: near a singularity)"
        return f"{value} (sigma_min {sigma:.3g}: 1 N m of joint torque reads as up to {1.0 / sigma:.3g} N there)"

    lines.append(f"  {where}: {at(peaks.force)}")
    if peaks.damped:
        lines.append(
            f"  {peaks.damped} of {peaks.samples} samples damped near a singularity (column 'singular')"
            + (
                ""
                if not peaks.force.damped
                else f"; peak where not damped: {at(peaks.undamped)}"
                if peaks.undamped is not None
                else f": every sample, no force at {peaks.frame} can be read from this log"
            )
        )
    return "\n".join(lines)
