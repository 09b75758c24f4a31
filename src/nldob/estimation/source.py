r"""A log to estimate, chunk by chunk, wherever it comes from: a file on disk or a log in memory.

:class:`LogSource` is the one thing the estimation pipeline reads. It has the
log's joints, notes, epoch and velocity scheme, its
:class:`~nldob.io.timeline.Timeline` (sample count, the median step that is
the observer's nominal :math:`\Delta t`, whether every step is equal, the
gaps) and its rows as :class:`~nldob.io.log.JointLog` chunks of at most
:attr:`LogSource.rows` samples.

- :meth:`LogSource.open` reads a file through the format's one reader
  (:func:`nldob.io.chunked.open_chunks`): the times once for the timeline,
  then the rows a chunk at a time, so memory does not grow with the log.
- :meth:`LogSource.of` serves a :class:`~nldob.io.log.JointLog` already in
  memory (a log read whole, a simulation's ``to_log``): its chunks are views
  of its rows.

Both compute the timeline with :meth:`Timeline.of <nldob.io.timeline.Timeline.of>`
from the same times, so a log has the same nominal step and the same gap
warning (:func:`warn_gap`, written here once) whichever way it is read.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

from nldob.exceptions import LogWarning
from nldob.io.artefacts import Clock
from nldob.io.bag import DEFAULT_TOPIC
from nldob.io.chunked import open_chunks
from nldob.io.chunks import CHUNK_ROWS, LogChunks
from nldob.io.log import ExtraJoints, JointLog, check_aligned, derived_scheme
from nldob.io.read import RobotJoints, check_locked_columns, read_log, warn_outside_limits, with_locked_note
from nldob.io.timeline import Timeline
from nldob.timing import VelocityScheme
from nldob.typing import Vector

#: A time step longer than this many median steps is reported as a gap.
GAP_FACTOR = 5.0
#: The observer's nominal step for a log of one sample [s] (there is no step to take the median of).
ONE_SAMPLE_STEP = 1e-3
#: Fewest rows of a chunk of a log in memory: enough for the block kernels to pay off.
MIN_MEMORY_ROWS = 1024
#: Progress updates a log in memory is cut into, at most (its chunks are at least MIN_MEMORY_ROWS long).
MEMORY_CHUNKS = 100


@dataclass
class LogSource:
    """A log opened for estimation (see the module docstring); build it with :meth:`open` or :meth:`of`.

    Attributes:
        source: The log's name, for messages.
        joint_names: One per column, the robot's ``dof_names``.
        notes: What was done to the data on the way in.
        start_ns: The epoch of ``t = 0`` in integer nanoseconds (a bag's first stamp; 0 otherwise).
        velocity_scheme: How the velocities were obtained (:mod:`nldob.timing`).
        timeline: The times' summary.
        rows: Samples per chunk.
    """

    source: str
    joint_names: tuple[str, ...]
    notes: tuple[str, ...]
    start_ns: int
    velocity_scheme: VelocityScheme
    timeline: Timeline
    rows: int
    _file: LogChunks | None = None
    _log: JointLog | None = None

    @classmethod
    def open(
        cls,
        path: str | os.PathLike[str],
        robot: RobotJoints,
        topic: str = DEFAULT_TOPIC,
        extra_joints: ExtraJoints | None = None,
        rows: int = CHUNK_ROWS,
        timeline: Timeline | None = None,
        clock: Clock = "auto",
    ) -> LogSource:
        """A log file, read by its format's reader a chunk at a time; its times read now (gaps warned of).

        Args:
            path: Any log :func:`nldob.read_log` reads.
            robot: The robot whose joints are read, in its order.
            topic: The JointState topic of a bag.
            extra_joints: As in ``read_log``.
            rows: Samples per chunk.
            timeline: The log's timeline if known already: not read again, nor its gaps or dead channels
                warned of.
            clock: As in ``read_log``.

        Raises:
            LogFormatError, LogFileNotFoundError: As ``read_log``.
        """
        if not robot.accepts_joint_angles:
            read_log(path, robot, clock=clock)  # raises read_log's error for a robot with multi-DoF joints
        extra_joints, present = check_locked_columns(path, robot, topic, extra_joints, clock)
        log = open_chunks(path, robot.dof_names, robot.name, extra_joints, topic, rows, clock=clock)
        notes = with_locked_note(log.notes, present, robot.name) if present else log.notes
        known = timeline is not None
        timeline = timeline if timeline is not None else Timeline.of(log.times(), GAP_FACTOR)
        scheme = derived_scheme(len(log.differentiated), len(log.joint_names))
        opened = cls(log.source, log.joint_names, notes, log.start_ns, scheme, timeline, rows, _file=log)
        if not known:
            log.warn_frozen()
            warn_gap(opened.source, timeline)
        return opened

    @classmethod
    def of(cls, log: JointLog, robot: RobotJoints | None = None, rows: int | None = None) -> LogSource:
        """A log in memory; with ``robot``, checked to be aligned to it (gaps warned of).

        Args:
            log: The log.
            robot: The robot it must be aligned to (``read_log(path, robot)``), or ``None``.
            rows: Samples per chunk (``None``: the log cut into at most :data:`MEMORY_CHUNKS` chunks of at
                least :data:`MIN_MEMORY_ROWS`, so that a progress bar moves).

        Raises:
            LogFormatError: The log is not aligned to ``robot``.
        """
        if robot is not None:
            check_aligned(log, robot.dof_names, robot.name)
        timeline = Timeline.of(iter([log.t]), GAP_FACTOR)
        warn_gap(log.source, timeline)
        size = rows if rows is not None else max(MIN_MEMORY_ROWS, -(-len(log) // MEMORY_CHUNKS))
        return cls(log.source, log.joint_names, log.notes, log.start_ns, log.velocity_scheme, timeline, size, _log=log)

    @property
    def nominal_step(self) -> float:
        """The observer's nominal step: the median step (:data:`ONE_SAMPLE_STEP` for one sample)."""
        return timeline_step(self.timeline)

    def times(self) -> Iterator[Vector]:
        """The times, chunk by chunk."""
        if self._file is not None:
            yield from self._file.times()
        elif self._log is not None:
            yield self._log.t

    def chunks(self, start: int = 0, stop: int | None = None) -> Iterator[JointLog]:
        """Rows ``start .. stop - 1`` (``None``: to the end), a chunk of at most :attr:`rows` at a time."""
        if self._file is not None:
            yield from self._file.chunks(self.timeline.uniform_step, start, stop)
            return
        log = self._log
        if log is None:  # pragma: no cover - built by open() or of()
            return
        end = len(log) if stop is None else min(stop, len(log))
        for a in range(start, end, self.rows):
            rows = slice(a, min(a + self.rows, end))
            yield JointLog(
                log.t[rows],
                log.position[rows],
                log.velocity[rows],
                log.effort[rows],
                log.joint_names,
                log.source,
                log.notes,
                log.start_ns,
                log.velocity_scheme,
            )

    def warn_outside_limits(self, chunk: JointLog, robot: RobotJoints) -> bool:
        """Warn, as ``read_log`` does, if ``chunk`` leaves the robot's position limits; whether it warned.

        A log in memory was read (and warned about) whole by ``read_log``: nothing is warned again.
        """
        if self._file is None:
            return True
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            warn_outside_limits(chunk, robot)
        for warning in caught:
            warnings.warn(warning.message, warning.category, stacklevel=3)
        return bool(caught)


def timeline_step(timeline: Timeline) -> float:
    """The one nominal-step rule: the timeline's median step, :data:`ONE_SAMPLE_STEP` for one sample."""
    median = timeline.median_step
    return median if median is not None else ONE_SAMPLE_STEP


def nominal_step(log: JointLog) -> float:
    """The nominal step of a log in memory: :attr:`LogSource.nominal_step`'s rule, without its gap warning."""
    return timeline_step(Timeline.of(iter([log.t]), GAP_FACTOR))


def warn_gap(source: str, timeline: Timeline) -> None:
    """Warn (:class:`~nldob.exceptions.LogWarning`) of the steps longer than :data:`GAP_FACTOR` median steps."""
    gap, median = timeline.gap, timeline.median_step
    if gap is None or median is None:
        return
    warnings.warn(
        f"{source}: {gap.count} gap(s) in time, the first of {gap.step:.4g} s after t = {gap.before:.6g} s "
        f"(sample {gap.index}; {gap.step / median:.0f} times the median step {median:.4g} s); "
        "the observer steps over it with the real time step",
        LogWarning,
        stacklevel=4,
    )
