r"""A recorded joint log and the checks every log format shares.

A log holds the three fields of ROS ``sensor_msgs/JointState`` per joint,
sampled at times :math:`t_k` (seconds, strictly increasing, not necessarily
regular): ``position`` (joint angles as logged, one per joint, continuous
joints included), ``velocity`` and ``effort`` (the applied torque
:math:`\tau_k`, held until :math:`t_{k+1}` by the observers' convention).

When a log has no velocity for a joint, it is differentiated from the
positions with ``numpy.gradient`` (second-order central differences on the
real, possibly irregular, time steps) after ``numpy.unwrap``, so a continuous
joint logged in :math:`(-\pi, \pi]` does not jump by :math:`2\pi`. The log's
``notes`` say so.

The readers (:mod:`nldob.io.csv`, :mod:`nldob.io.npz`, :mod:`nldob.io.bag`)
select the robot's joints by name with :func:`select_joints`; their chunks
are validated by :mod:`nldob.io.chunks` with :func:`check_values`, which
raises :class:`~nldob.exceptions.LogFormatError` with a one-line message
naming the file, the row and the column or joint. A time column's unit is
decided from the whole column by :func:`guess_time_scale` and applied to each
chunk by :class:`TimeScale`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from nldob.exceptions import LogFormatError
from nldob.timing import VelocityScheme
from nldob.typing import Matrix, Vector

#: The per-joint fields of ``sensor_msgs/JointState`` a log carries.
FIELDS: tuple[str, ...] = ("position", "velocity", "effort")
#: What to do with joints the robot does not have.
ExtraJoints = Literal["error", "ignore"]


@dataclass(frozen=True)
class JointLog:
    """Joint samples, one row per sample and one column per joint.

    Attributes:
        t: Sample times in seconds (N,), strictly increasing.
        position: Joint angles (or slider positions) as logged (N, n).
        velocity: Joint velocities (N, n); differentiated where the log had none.
        effort: Applied joint torques or forces (N, n).
        joint_names: The joint of each column (n names).
        source: Where the log came from (a file name), for messages.
        notes: What was done to the data on the way in ("velocity differentiated", ...).
        velocity_scheme: How the velocities were obtained (:mod:`nldob.timing`): ``"sampled"`` as logged, or
            ``"central_difference"`` when the reader differentiated every column (the observers then pair
            each step with the torque that matches it).
        start_ns: The epoch of ``t = 0`` in integer nanoseconds: a bag's first stamp (so that
            outputs stamped ``start_ns + round(1e9 t)`` line up with the recording), 0 for CSV and NPZ.
        path: The file (or bag directory) the log was read from, ``None`` for a log made in memory;
            writers never replace it (:func:`nldob.write_estimate`).
    """

    t: Vector
    position: Matrix
    velocity: Matrix
    effort: Matrix
    joint_names: tuple[str, ...]
    source: str = "<memory>"
    notes: tuple[str, ...] = field(default=())
    start_ns: int = 0
    velocity_scheme: VelocityScheme = "sampled"
    path: str | None = None

    def __post_init__(self) -> None:
        """Check that every array has N rows and n columns."""
        n, width = len(self.t), len(self.joint_names)
        for name in FIELDS:
            array = getattr(self, name)
            if array.shape != (n, width):
                raise LogFormatError(f"{self.source}: {name} has shape {array.shape}, expected ({n}, {width})")

    def __len__(self) -> int:
        """Number of samples."""
        return len(self.t)

    @property
    def steps(self) -> Vector:
        """Time steps :math:`t_k - t_{k-1}` (N - 1,)."""
        return np.diff(self.t)


def select_joints(
    available: Sequence[str],
    wanted: Sequence[str] | None,
    source: str,
    robot_name: str = "the robot",
    extra_joints: ExtraJoints = "error",
    what: str = "joint",
) -> tuple[list[int], list[str]]:
    """Map the robot's joints to the log's columns by name.

    Args:
        available: Joint names the log has, in its order.
        wanted: Joint names the robot has, in its order (``None``: keep the log's).
        source: The log's name, for messages.
        robot_name: The robot's name, for messages.
        extra_joints: ``"error"``: a joint the robot lacks is an error;
            ``"ignore"``: it is dropped (and said in the notes).
        what: How the log names a joint's data in messages (``"column 'position.J'"``...).

    Returns:
        For each wanted joint, the index of its column in ``available``; and notes.

    Raises:
        LogFormatError: A log of another robot (no joint in common), a joint of
            the robot that the log lacks, or (with ``"error"``) a joint the robot lacks.
    """
    if wanted is None:
        return list(range(len(available))), []
    index = {name: k for k, name in enumerate(available)}
    present = [name for name in wanted if name in index]
    extra = [name for name in available if name not in set(wanted)]
    if not present:
        raise LogFormatError(
            f"{source} is not a log of {robot_name}: none of its joints ({_short(available)}) is one of "
            f"{robot_name}'s ({_short(wanted)})"
        )
    missing = [name for name in wanted if name not in index]
    if missing:
        raise LogFormatError(
            f"{source} has no {what} for joint {missing[0]!r} of {robot_name}"
            + (f" (nor for {_short(missing[1:])})" if len(missing) > 1 else "")
            + f"; it has {_short(available)}"
        )
    notes = []
    if extra:
        if extra_joints == "error":
            raise LogFormatError(
                f"{source}: joint {extra[0]!r} is not a joint of {robot_name} ({_short(wanted)}); "
                "drop it or pass extra_joints='ignore' (--ignore-extra-joints)"
            )
        notes.append(f"ignored joints that {robot_name} does not have: {', '.join(extra)}")
    return [index[name] for name in wanted], notes


def check_values(
    source: str,
    t: Vector,
    fields: dict[str, Matrix],
    row_label: Callable[[int], str],
    column_label: Callable[[str, int], str],
    time_unit: str = " s",
) -> None:
    """Raise on a non-finite number or on time that does not increase strictly.

    Args:
        source: The log's name, for messages.
        t: Sample times (N,), in seconds or as the file has them (integers included).
        fields: Arrays (N, n) by field name (``"position"``, ...).
        row_label: Names row k as the file does (``"line 12"``, ``"message 57"``).
        column_label: Names column j of a field as the file does.
        time_unit: The unit of ``t`` in messages (``""``: the file's own, before it is known).

    Raises:
        LogFormatError: With the first offending row and column.
    """
    if len(t) == 0:
        raise LogFormatError(f"{source} has no samples")
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        k = int(bad_t[0])
        raise LogFormatError(f"{source}: {row_label(k)}: t is {t[k]}, expected a finite time in seconds")
    for name, array in fields.items():
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            k, j = (int(i) for i in bad[0])
            count = int(np.any(~np.isfinite(array), axis=1).sum())
            raise LogFormatError(
                f"{source}: {row_label(k)}: {column_label(name, j)} is {array[k, j]} "
                f"({count} row{'s' if count > 1 else ''} with non-finite {name}); drop or fill these rows"
            )
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        k = int(back[0]) + 1
        verb = "repeats" if t[k] == t[k - 1] else "goes back to"
        now, before = _time(t[k]) + time_unit, _time(t[k - 1]) + time_unit
        raise LogFormatError(
            f"{source}: {row_label(k)}: time {verb} t = {now} after t = {before} "
            "(time must increase strictly; sort the log or drop duplicate rows)"
        )


def _time(value: np.generic) -> str:
    """A time as a file writes it: a whole number as an integer, another float as its shortest repr."""
    number = float(value)
    if isinstance(value, np.integer) or (number.is_integer() and abs(number) < 2.0**53):
        return str(int(value))
    return repr(number)


def check_unique(source: str, names: Sequence[str], what: str, position: Callable[[int], str]) -> None:
    """Raise if a joint (or column) is named twice: which of the two is the joint's data would be a guess.

    Args:
        source: The log's name, for messages.
        names: The names, in the file's order.
        what: What a name labels (``"column"``, ``"joint_names entry"``, ...).
        position: Names the place of entry k as the file does (``"column 3"``, ``"index 2"``).

    Raises:
        LogFormatError: Naming the first repeated name and both places.
    """
    first: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in first:
            raise LogFormatError(
                f"{source}: {what} {name!r} appears twice ({position(first[name])} and {position(k)}); "
                "each joint needs exactly one"
            )
        first[name] = k


#: Integer time units by the median step they imply (in units): the unit whose step is 0.1 to 100 ms at 10 Hz-10 kHz.
_INTEGER_UNITS: tuple[tuple[float, float, str], ...] = ((1e5, 1e-9, "nanoseconds"), (1e2, 1e-6, "microseconds"))


@dataclass(frozen=True)
class TimeScale:
    """How a log's time column becomes seconds: as it is, or integers from the first sample times a unit.

    Attributes:
        factor: Seconds per unit of the column (``None``: the column is seconds, kept as it is).
        start: The column's first value (an integer), subtracted as an integer before scaling.
        notes: What was guessed (:func:`guess_time_scale`'s note), for the log's notes.
    """

    factor: float | None = None
    start: int = 0
    notes: tuple[str, ...] = ()

    def seconds(self, raw: npt.NDArray[np.generic]) -> Vector:
        """The times of a chunk of the column in seconds (a new C-contiguous float64 array)."""
        if self.factor is None:
            return np.array(raw, dtype=np.float64, order="C")
        return self.from_relative(np.asarray(raw).astype(np.int64) - np.int64(self.start))

    def from_relative(self, relative: npt.NDArray[np.int64]) -> Vector:
        """Seconds of integer times already measured from :attr:`start` (what :meth:`seconds` scales)."""
        factor = 1.0 if self.factor is None else self.factor
        return np.ascontiguousarray(relative.astype(np.float64) * factor)


def integral(raw: npt.NDArray[np.generic]) -> bool:
    """Whether a chunk of a time column holds integers only (exactly as int64: below :math:`2^{63}`)."""
    if raw.dtype.kind in "iu":
        return True
    values = np.asarray(raw, dtype=np.float64)
    return bool(np.all(np.abs(values) < 2.0**63)) and np.array_equal(values, np.round(values))


def guess_time_scale(samples: int, whole: bool, start: int, median_step: float | None) -> TimeScale:
    """The unit of a time column, from the whole column: seconds, or integer ns, us or ms (with a note).

    A time column of integers (``whole``) whose median step is at least 1 is
    not seconds (a joint log sampled at 1 Hz or slower cannot feed an
    observer): it is read as milliseconds for a median step below 100,
    microseconds below :math:`10^5` and nanoseconds above (the unit that puts
    the sampling rate between 10 Hz and 10 kHz), measured from the first
    sample, and said in the notes. Integer times are subtracted as integers
    (:meth:`TimeScale.seconds`), so epoch stamps lose no precision.

    Args:
        samples: Length of the column.
        whole: Whether every value of the column is an integer (:func:`integral`).
        start: The column's first value (when ``whole``).
        median_step: ``numpy.median`` of the column's steps (when ``whole`` and two samples or more).
    """
    if samples < 2 or not whole or median_step is None or median_step < 1.0:
        return TimeScale()
    step = median_step
    scale, unit = next(((s, u) for bound, s, u in _INTEGER_UNITS if step >= bound), (1e-3, "milliseconds"))
    note = (
        f"t read as integer {unit} (median step {step:.6g}, {1.0 / (step * scale):.4g} Hz) and converted to seconds "
        f"from the first sample, at {float(start) * scale:.9g} s; write t in seconds to avoid the guess"
    )
    return TimeScale(scale, start, (note,))


def check_aligned(log: JointLog, names: Sequence[str], robot_name: str) -> None:
    """Raise unless the log's columns are exactly ``names`` (a robot's ``dof_names``) in order."""
    if tuple(log.joint_names) != tuple(names):
        raise LogFormatError(
            f"{log.source}: columns {', '.join(log.joint_names)} are not {robot_name}'s "
            f"{', '.join(names)}; read it with read_log(path, robot)"
        )


def differentiate(t: Vector, position: Matrix) -> Matrix:
    """Velocities from positions: ``numpy.gradient`` of the unwrapped angles over the real times."""
    if len(t) < 2:
        return np.zeros_like(position)
    return np.asarray(np.gradient(np.unwrap(position, axis=0), t, axis=0, edge_order=1), dtype=np.float64)


def differentiated_note(joint_names: Sequence[str], columns: Sequence[int]) -> list[str]:
    """The note of a log whose velocity of ``columns`` is differentiated (none: no note)."""
    if not len(columns):
        return []
    return [
        f"velocity differentiated from position for {_short([joint_names[j] for j in columns])} "
        "(numpy.gradient over the real time steps; no velocity in the log)"
    ]


def derived_scheme(differentiated: int, joints: int) -> VelocityScheme:
    """The velocity scheme of a log with ``differentiated`` of its ``joints`` columns differentiated.

    ``numpy.gradient`` is the central difference inside the log, so a log differentiated throughout is
    ``"central_difference"``; a log with some measured velocities keeps ``"sampled"`` (one torque timing
    serves every joint).
    """
    return "central_difference" if joints and differentiated == joints else "sampled"


def _short(names: Sequence[str], most: int = 6) -> str:
    shown = ", ".join(names[:most])
    return shown + (f", ... ({len(names)} in all)" if len(names) > most else "")
