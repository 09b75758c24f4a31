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
filtering); positions are not filtered. :data:`~nldob.friction.EDGE_PERIODS`
cut-off periods at each end of a segment are dropped (the filter's start-up),
and the samples are then kept every :math:`\lfloor f_s / 4f_c\rfloor`-th:
above the filter's band, neighbouring samples carry no new information and
their errors are correlated.

A step longer than :data:`GAP_FACTOR` median steps splits the log into
segments filtered apart; segments too short for the filter are dropped, and
the notes say so.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from nldob import _checks
from nldob.exceptions import InvalidParameterError, LogFormatError
from nldob.friction import EDGE_PERIODS
from nldob.io.artefacts import check_live_channels
from nldob.io.log import JointLog, check_aligned
from nldob.model import RobotModel
from nldob.timing import VelocityScheme, matched_torque
from nldob.typing import Matrix

#: A step longer than this many median steps splits a log.
GAP_FACTOR = 5.0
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
    breaks = [0, *(int(k) + 1 for k in np.flatnonzero(steps > GAP_FACTOR * median)), len(log)]
    parts, notes = [], []
    trim = max(1, math.ceil(EDGE_PERIODS / (cutoff * median)))
    every = max(1, math.floor(1.0 / (SAMPLES_PER_PERIOD * cutoff * median)))
    for start, stop in itertools.pairwise(breaks):
        if stop - start <= 2 * trim + 12:  # sosfiltfilt pads 3 (order + 1) samples each side
            notes.append(f"{log.source}: samples {start} to {stop - 1} dropped, too short for a {cutoff:g} Hz filter")
            continue
        parts.append(_segment(robot, log, slice(start, stop), cutoff, median, velocity, trim, every))
    if not parts:
        raise LogFormatError(
            f"{log.source}: no stretch of the log lasts the {2 * EDGE_PERIODS / cutoff:.3g} s a {cutoff:g} Hz "
            "zero-phase filter needs at its ends"
        )
    if len(breaks) > 2:
        notes.append(f"{log.source}: {len(breaks) - 2} gap(s) in time; segments filtered separately")
    kept = sum(len(part) for part in parts)
    notes.append(f"{log.source}: {kept} samples kept (every {every}, {EDGE_PERIODS / cutoff:.3g} s off each end)")
    return concatenate(parts, tuple(notes))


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
    cutoff: float,
    step: float,
    velocity: VelocityScheme,
    trim: int,
    every: int,
) -> Samples:
    """The samples of one gap-free segment of ``log``."""
    import scipy.signal  # imported here, as in nldob.friction: scipy.signal takes ~0.6 s to import

    t = log.t[rows]
    sos = scipy.signal.butter(4, cutoff, fs=1.0 / step, output="sos")
    v = scipy.signal.sosfiltfilt(sos, log.velocity[rows], axis=0)
    tau = scipy.signal.sosfiltfilt(sos, matched_torque(log.effort[rows], velocity), axis=0)
    sign = scipy.signal.sosfiltfilt(sos, np.sign(log.velocity[rows]), axis=0)
    angles = np.unwrap(log.position[rows], axis=0)
    keep = np.arange(trim, len(t) - trim, every)  # interval k - 1/2 for each kept k >= 1
    mid_angles = 0.5 * (angles[keep - 1] + angles[keep])
    return Samples(
        q=np.array([robot.from_joint_angles(row) for row in mid_angles]).reshape(len(keep), robot.nq),
        v=0.5 * (v[keep - 1] + v[keep]),
        a=(v[keep] - v[keep - 1]) / np.diff(t)[keep - 1, np.newaxis],
        tau=tau[keep - 1],
        sign=0.5 * (sign[keep - 1] + sign[keep]),
    )
