r"""Estimating a log on disk chunk by chunk, the estimate written as it comes, in memory that does not grow.

:func:`stream_estimate` is the one pipeline of :mod:`nldob.estimation.pipeline`
(:func:`~nldob.estimation.pipeline.open_estimation`,
:func:`~nldob.estimation.pipeline.estimate_chunks`) with a file as its source
(:meth:`LogSource.open <nldob.estimation.source.LogSource.open>`: the times read
once for the timeline, then the rows a chunk at a time) and a writer as its sink
(:mod:`nldob.streaming.writers`, a temporary file renamed at the end). The
numbers are those of :func:`nldob.estimate_log` on the log read whole, bit for
bit: the same reader, the same observer set-up, the same block kernel. The
wrench at a frame is a per-sample damped least-squares solve, done per chunk
(:func:`nldob.wrench.contact_wrench_result`), its singularity warnings gathered
into one (:class:`WrenchWarnings`).

Memory: two chunks of the log, one of the estimate, and the writer's buffers
(``benchmarks/bench_batch.py`` measures it against the log's length).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from nldob.estimation.peaks import Peaks
from nldob.estimation.pipeline import (
    EstimatedChunk,
    ObserverOptions,
    Progress,
    Settings,
    Stream,
    estimate_chunks,
    open_estimation,
)
from nldob.estimation.source import LogSource
from nldob.exceptions import SingularityWarning
from nldob.friction import FrictionModel
from nldob.io.artefacts import Clock
from nldob.io.bag import DEFAULT_TOPIC
from nldob.io.chunks import CHUNK_ROWS
from nldob.io.log import ExtraJoints
from nldob.io.timeline import Timeline
from nldob.io.writers import Inputs, atomic_path
from nldob.model import RobotModel
from nldob.streaming.writers import open_writer, stream_format
from nldob.timing import VelocityScheme
from nldob.typing import Discretization, ObserverName, Vector
from nldob.units import effort_units
from nldob.wrench import WrenchResult, contact_wrench_result, frame_id


@dataclass(frozen=True)
class StreamedEstimate:
    """What :func:`stream_estimate` wrote, and a summary of the numbers.

    Attributes:
        path: The output file.
        peaks: The estimate's peaks, gathered chunk by chunk (``nldob.estimation.output.summary`` prints them).
        notes: How the estimate was made.
    """

    path: Path
    peaks: Peaks
    notes: tuple[str, ...] = field(default=())

    @property
    def samples(self) -> int:
        """Rows written."""
        return self.peaks.samples

    @property
    def start(self) -> float:
        """First sample time."""
        return self.peaks.start

    @property
    def end(self) -> float:
        """Last sample time."""
        return self.peaks.end

    @property
    def joint_names(self) -> tuple[str, ...]:
        """One per estimated joint."""
        return self.peaks.joint_names

    @property
    def frame(self) -> str | None:
        """The wrench's frame, or ``None``."""
        return self.peaks.frame

    @property
    def peak(self) -> Vector:
        """Largest absolute estimate per joint."""
        return self.peaks.peak

    @property
    def rms(self) -> Vector:
        """Root mean square of the estimate per joint."""
        return self.peaks.rms

    @property
    def peak_force(self) -> float | None:
        """Largest absolute force component at the frame (``None`` without one)."""
        return None if self.peaks.force is None else self.peaks.force.value


#: Open a log file for estimation and read its times: :meth:`nldob.estimation.source.LogSource.open`.
scan_log = LogSource.open


@contextlib.contextmanager
def open_stream(
    log_path: str | os.PathLike[str],
    robot: RobotModel,
    settings: Settings,
    topic: str = DEFAULT_TOPIC,
    extra_joints: ExtraJoints | None = None,
    rows: int = CHUNK_ROWS,
    timeline: Timeline | None = None,
    scanned: LogSource | None = None,
    clock: Clock = "auto",
) -> Iterator[Stream]:
    """Open a log file and set up its observer (:func:`nldob.estimation.pipeline.open_estimation`).

    Args:
        log_path: The log (any format ``nldob.read_log`` reads).
        robot: The robot; its friction is restored when the stream closes.
        settings: The observer and what goes with it.
        topic: The JointState topic of a bag.
        extra_joints: As in ``read_log``.
        rows: Samples per chunk.
        timeline: The log's timeline if known already (it is then not read again, nor its gaps warned about).
        scanned: The log already opened by :func:`scan_log` (``topic``, ``extra_joints``, ``rows``,
            ``timeline`` and ``clock`` are then not used), or ``None``.
        clock: How the stamps become times, as in ``read_log``.

    Raises:
        LogFormatError, LogFileNotFoundError: As ``read_log``.
        InvalidParameterError: Unknown observer, discretization or frame, bad gain.
    """
    if settings.frame is not None:
        frame_id(robot, settings.frame)  # fail before reading the log
    source = (
        scanned if scanned is not None else LogSource.open(log_path, robot, topic, extra_joints, rows, timeline, clock)
    )
    with open_estimation(source, robot, settings) as stream:
        yield stream


class WrenchWarnings:
    """The contact wrench of chunk after chunk, its singularity warnings gathered into one."""

    def __init__(self, robot: RobotModel, frame: str, mode: str = "full") -> None:
        """Nothing warned yet; ``mode`` is :func:`~nldob.wrench.contact_wrench_result`'s."""
        self.robot, self.frame, self.mode = robot, frame, mode
        self._first: tuple[str, int, int] | None = None
        self._chunks = self._warned = 0

    def __call__(self, chunk: EstimatedChunk) -> WrenchResult:
        """The wrenches of a chunk's samples (N, 6), where they are damped and the smallest singular values (N,)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SingularityWarning)
            wrench = contact_wrench_result(
                self.robot, chunk.log.position, chunk.external_effort, self.frame, mode=self.mode
            )
        self._chunks += 1
        singular = [w for w in caught if issubclass(w.category, SingularityWarning)]
        if singular:
            self._warned += 1
            if self._first is None:
                self._first = (str(singular[0].message), chunk.offset, chunk.offset + len(chunk.log) - 1)
        for other in caught:
            if other not in singular:
                warnings.warn(other.message, other.category, stacklevel=2)
        return wrench

    def warn(self) -> None:
        """One warning for the whole log: the first chunk's, and how many chunks had such samples."""
        if self._first is not None:
            message, a, b = self._first
            warnings.warn(
                f"{message} [in the chunk of samples {a}-{b}; {self._warned} of {self._chunks} chunks "
                "have samples near a singularity]",
                SingularityWarning,
                stacklevel=3,
            )


def stream_estimate(
    log_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    robot: RobotModel,
    gain: float | None,
    observer: ObserverName = "ndob",
    discretization: Discretization | None = None,
    friction: FrictionModel | str | os.PathLike[str] | None = None,
    frame: str | None = None,
    topic: str = DEFAULT_TOPIC,
    extra_joints: ExtraJoints | None = None,
    rows: int = CHUNK_ROWS,
    progress: Progress | None = None,
    metadata: dict[str, str] | None = None,
    velocity: VelocityScheme | None = None,
    scanned: LogSource | None = None,
    inputs: Inputs = (),
    options: ObserverOptions | None = None,
    clock: Clock = "auto",
    wrench_mode: str = "full",
) -> StreamedEstimate:
    """Estimate a log on disk chunk by chunk and stream the estimate to ``out_path``.

    The output equals ``write_estimate(out_path, estimate_log(read_log(log_path,
    robot), robot, gain, ...))`` (the same numbers, bit for bit; the same text
    for CSV), with a Parquet layout besides CSV and NPZ; memory does not grow
    with the log's length. See :func:`open_stream` for the arguments.

    Args:
        log_path: The log.
        out_path: ``.csv``, ``.npz`` or ``.parquet`` (written atomically).
        robot: The robot.
        gain: The observer gain.
        observer: ``"ndob"`` or ``"momentum"``.
        discretization: The observer's discretization.
        friction: A friction model or its YAML path.
        frame: A frame for the contact wrench.
        topic: The JointState topic of a bag.
        extra_joints: As in ``read_log``.
        rows: Samples per chunk.
        progress: Called with (samples done, total) after each chunk.
        metadata: Extra text for the output's metadata (Parquet).
        velocity: How the velocities were obtained; ``None``: as ``estimate_log`` decides for the log.
        scanned: The log as :func:`scan_log` opened it (e.g. to choose the gain from its step), or ``None``.
        inputs: Files the output must never replace (:func:`nldob.io.writers.check_output`).
        options: What the higher-order, Kalman and sliding-mode observers need.
        clock: How the stamps become times, as in ``read_log``.
        wrench_mode: ``"full"`` (the 6-D wrench at ``frame``) or ``"force"`` (the force alone).

    Returns:
        The output's path and a summary of the estimate.
    """
    suffix = stream_format(out_path)  # a bad extension fails before the long part
    settings = Settings(gain, observer, discretization, friction, frame, velocity, options, wrench_mode)
    with open_stream(log_path, robot, settings, topic, extra_joints, rows, scanned=scanned, clock=clock) as s:
        wrenches = WrenchWarnings(robot, frame, wrench_mode) if frame is not None else None
        info = {**(metadata or {}), "notes": "\n".join(s.notes), "source": s.log.source}
        peaks = Peaks(tuple(robot.dof_names), effort_units(robot), frame)
        total = s.timeline.samples
        with atomic_path(out_path, inputs) as temporary:
            writer = open_writer(
                temporary, suffix, robot.dof_names, frame, total, info, s.log.start_ns, effort_units(robot)
            )
            try:
                for chunk in estimate_chunks(s, progress=progress):
                    wrench = None if wrenches is None else wrenches(chunk)
                    writer.write(chunk.log.t, chunk.external_effort, wrench)
                    flags = (
                        () if wrench is None else (wrench.wrench, wrench.singular, wrench.sigma_min, wrench.observable)
                    )
                    peaks.add(chunk.log.t, chunk.external_effort, *flags)
            except BaseException:
                writer.abort()
                raise
            writer.close()
        if wrenches is not None:
            wrenches.warn()
        return StreamedEstimate(Path(out_path), peaks, s.notes)
