r"""Contact-free logs turned into filtered samples of (q, v, a, tau) for identification.

Each sample sits at the middle of a sampling interval, :math:`t_{k-1/2}`,
where the measurements pair without a half-sample shift (the observers'
pairing, :mod:`nldob.timing`):

.. math::

    q_{k-\frac12} = \tfrac12(q_{k-1} + q_k), \quad
    \dot q_{k-\frac12} = \tfrac12(\dot q_{k-1} + \dot q_k), \quad
    \ddot q_{k-\frac12} = (\dot q_k - \dot q_{k-1})/\Delta t_k, \quad
    \tau_{k-\frac12} = \tilde\tau_{k-1},

with :math:`\tilde\tau` the torque matched to how the log's velocities were
obtained (:func:`nldob.timing.matched_torque`; :math:`\tau_{k-1}` itself for
sampled velocities). Velocity, matched torque and :math:`\operatorname{sgn}\dot q`
(for Coulomb friction) are first passed through the same zero-phase
Butterworth low-pass (order 4, ``scipy.signal.sosfiltfilt``, as
:mod:`nldob.friction` does), so the acceleration is a derivative of the
filtered velocity and the fit compares like with like (Gautier's parallel
filtering); positions are not filtered. The samples are then kept every
:math:`\lfloor f_s / 4f_c\rfloor`-th: above the filter's band, neighbouring
samples carry no new information and their errors are correlated.

**Segments and their edges.** The filter runs on a regular grid of the
median step :math:`\Delta`: within a segment the filtered signals are
interpolated linearly onto the grid, filtered, and read back at the log's own
times, so a short dropout (a few missing samples) is bridged instead of
cutting the log. A dropout is bridged while it is shorter than
:math:`\max(5\Delta, 1/(4 f_c))` (:data:`GAP_FACTOR`, :data:`SAMPLES_PER_PERIOD`):
a quarter of the cut-off period is the decimation interval, below which the
filtered band holds nothing the interpolation misses. A longer gap splits the
log into segments filtered apart. At a segment's edges the zero-phase filter
sees what lies beyond the data (its padding): a sample is kept only where the
filter's own two-sided impulse response (that of ``sosfiltfilt``) puts less
than :data:`EDGE_WEIGHT` of its absolute weight beyond the edge
(:func:`edge_samples`; about 3.6 cut-off periods for the order-4 Butterworth,
0.36 s at 10 Hz), and where its derivative stencil (:math:`k-1, k`) lies in
the segment. Segments too short for that are dropped, and the notes say so.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError, LogFormatError
from nldob.io.artefacts import check_live_channels
from nldob.io.log import JointLog, check_aligned
from nldob.model import RobotModel
from nldob.timing import VelocityScheme, matched_torque
from nldob.typing import Matrix

#: A step longer than this many median steps (and than 1 / (SAMPLES_PER_PERIOD f_c)) splits a log.
GAP_FACTOR = 5.0
#: The share of the filter's impulse response allowed beyond a segment's edge at a kept sample.
EDGE_WEIGHT = 1e-4
#: Order of the zero-phase Butterworth low-pass.
FILTER_ORDER = 4
#: Decimated samples per cut-off period.
SAMPLES_PER_PERIOD = 4.0


@dataclass(frozen=True)
class Samples:
    """Filtered mid-interval samples of one or more logs.

    Attributes:
        q: Configurations (M, nq).
        v: Velocities (M, nv).
        a: Accelerations (M, nv).
        tau: Applied torques (M, nv).
        sign: Filtered sgn(v), the Coulomb regressor (M, nv).
        notes: What was done (segments, samples kept).
    """

    q: Matrix
    v: Matrix
    a: Matrix
    tau: Matrix
    sign: Matrix
    notes: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.v.shape[0])


def log_samples(robot: RobotModel, log: JointLog, cutoff_hz: float, velocity: VelocityScheme = "sampled") -> Samples:
    """The filtered mid-interval samples of one log (see the module docstring).

    Args:
        robot: The robot (joints with one angle each).
        log: A contact-free log aligned to the robot.
        cutoff_hz: Low-pass cut-off [Hz], below the log's Nyquist frequency.
        velocity: How the log's velocities were obtained (:data:`nldob.timing.VELOCITY_SCHEMES`).

    Raises:
        LogFormatError: The log is not aligned to the robot, has a dead or frozen channel (a constant
            effort, a position that never moves), or is too short for the filter.
        InvalidParameterError: A cut-off at or above the Nyquist frequency.
    """
    check_aligned(log, robot.dof_names, robot.name)
    check_live_channels(log, "identification")
    cutoff = _checks.positive("cutoff_hz", cutoff_hz)
    steps = log.steps
    if len(steps) == 0:
        raise LogFormatError(f"{log.source} has {len(log)} sample: identification needs a log")
    median = float(np.median(steps))
    if cutoff >= 0.5 / median:
        raise InvalidParameterError(
            f"cutoff_hz = {cutoff:g} must be below the Nyquist frequency {0.5 / median:g} Hz of {log.source}"
        )
    import scipy.signal  # imported here, as in nldob.friction: scipy.signal takes ~0.6 s to import

    bridge = max(GAP_FACTOR * median, 1.0 / (SAMPLES_PER_PERIOD * cutoff))
    breaks = [0, *(int(k) + 1 for k in np.flatnonzero(steps > bridge)), len(log)]
    sos = scipy.signal.butter(FILTER_ORDER, cutoff, fs=1.0 / median, output="sos")
    edge = edge_samples(sos)
    parts, notes = [], []
    every = max(1, math.floor(1.0 / (SAMPLES_PER_PERIOD * cutoff * median)))
    for start, stop in itertools.pairwise(breaks):
        part = _segment(robot, log, slice(start, stop), sos, median, velocity, edge, every)
        if part is None:
            notes.append(f"{log.source}: samples {start} to {stop - 1} dropped, too short for a {cutoff:g} Hz filter")
            continue
        parts.append(part)
    if not parts:
        raise LogFormatError(
            f"{log.source}: no stretch of the log lasts the {2 * edge * median:.3g} s a {cutoff:g} Hz "
            "zero-phase filter needs at its ends"
        )
    if len(breaks) > 2:
        notes.append(
            f"{log.source}: {len(breaks) - 2} gap(s) in time longer than {bridge:.3g} s; segments filtered separately"
        )
    bridged = int(np.count_nonzero((steps > GAP_FACTOR * median) & (steps <= bridge)))
    if bridged:
        notes.append(f"{log.source}: {bridged} dropout(s) up to {bridge:.3g} s bridged (filtered on a regular grid)")
    kept = sum(len(part) for part in parts)
    notes.append(f"{log.source}: {kept} samples kept (every {every}, {edge * median:.3g} s off each segment's ends)")
    return concatenate(parts, tuple(notes))


def edge_samples(sos: Matrix) -> int:
    """Samples at a segment's edge whose filtered value depends on what lies beyond it (see the module docstring).

    The smallest d such that the two-sided impulse response of ``sosfiltfilt(sos)`` has less than
    :data:`EDGE_WEIGHT` of its absolute weight at distances beyond d (both sides together).
    """
    import scipy.signal

    half = 1 << 10
    while True:
        impulse = np.zeros(2 * half + 1)
        impulse[half] = 1.0
        weight = np.abs(scipy.signal.sosfiltfilt(sos, impulse, padlen=0))
        beyond = 2.0 * np.concatenate([np.cumsum(weight[:half])[::-1], [0.0]])  # beyond[d]: both tails past d
        inside = np.flatnonzero(beyond < EDGE_WEIGHT * weight.sum())
        if weight[0] < 1e-12 * weight.max() and inside.size:
            return max(1, int(inside[0]))
        half *= 2


def concatenate(parts: list[Samples], notes: tuple[str, ...] = ()) -> Samples:
    """The samples of several logs or segments, one after the other."""
    return Samples(
        q=np.vstack([part.q for part in parts]),
        v=np.vstack([part.v for part in parts]),
        a=np.vstack([part.a for part in parts]),
        tau=np.vstack([part.tau for part in parts]),
        sign=np.vstack([part.sign for part in parts]),
        notes=(*(note for part in parts for note in part.notes), *notes),
    )


def _segment(
    robot: RobotModel,
    log: JointLog,
    rows: slice,
    sos: Matrix,
    step: float,
    velocity: VelocityScheme,
    edge: int,
    every: int,
) -> Samples | None:
    """The samples of one segment of ``log`` (its steps bridged on the grid of ``step``); ``None``: too short."""
    import scipy.signal

    t = log.t[rows]
    grid = t[0] + step * np.arange(math.floor((t[-1] - t[0]) / step + 1e-9) + 1)
    padding = 3 * (2 * len(sos) + 1)  # sosfiltfilt's default padlen
    if len(grid) <= max(2 * edge + 2, padding):
        return None

    def filtered(signal: Matrix) -> Matrix:
        on_grid = np.column_stack([np.interp(grid, t, column) for column in signal.T])
        smooth = scipy.signal.sosfiltfilt(sos, on_grid, axis=0)
        return np.column_stack([np.interp(t, grid, column) for column in smooth.T])

    v = filtered(log.velocity[rows])
    tau = filtered(matched_torque(log.effort[rows], velocity))
    sign = filtered(np.sign(log.velocity[rows]))
    angles = np.unwrap(log.position[rows], axis=0)
    inside = np.flatnonzero((t - t[0] >= edge * step) & (t[-1] - t >= edge * step))
    keep = inside[inside >= 1][::every]  # interval k - 1/2 for each kept k: rows k - 1 and k in the segment
    if keep.size == 0:
        return None
    mid_angles = 0.5 * (angles[keep - 1] + angles[keep])
    return Samples(
        q=np.array([robot.from_joint_angles(row) for row in mid_angles]).reshape(len(keep), robot.nq),
        v=0.5 * (v[keep - 1] + v[keep]),
        a=(v[keep] - v[keep - 1]) / np.diff(t)[keep - 1, np.newaxis],
        tau=tau[keep - 1],
        sign=0.5 * (sign[keep - 1] + sign[keep]),
    )
