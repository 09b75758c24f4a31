"""The work a batch hands to its Dask workers: one log, or one log's plan, segments and stitch.

Every function here runs on a worker, takes and returns plain picklable
values, reads the log and writes its output itself (so the inputs and the
output directory must be at the same paths on every worker: a shared file
system), and loads the robot once per worker thread. A log's own errors (a
bad file, a robot that does not fit) do not raise: :func:`estimate_file` and
:func:`stitch_segments` return a ``failed`` row with the one-line reason, so
the other logs go on. Outputs are written in the run's staging folder and
renamed over their final name once complete, after
:func:`nldob.io.writers.check_output` has compared that name with every input
of the batch (every log, the URDF, the friction YAML); a killed worker leaves
only files in the staging folder, which the next run deletes
(:mod:`nldob.batch.outdir`).
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from nldob.batch.manifest import Fingerprint, Record
from nldob.batch.segments import Segment, WarmUp, bounds, plan, step_factor, warm_up
from nldob.batch.summary import LogSummary
from nldob.estimation.peaks import accumulate_squares, combine_squares, root_mean_square
from nldob.estimation.pipeline import EstimatedChunk, ObserverOptions, Settings, estimate_chunks
from nldob.io.artefacts import Clock
from nldob.io.chunks import CHUNK_ROWS
from nldob.io.log import ExtraJoints, JointLog
from nldob.io.timeline import Timeline
from nldob.io.writers import atomic_path, check_output
from nldob.model import RobotModel
from nldob.robot_variants import RobotVariant
from nldob.robots import load_variant
from nldob.streaming import open_stream, stream_estimate
from nldob.streaming.estimate import WrenchWarnings
from nldob.streaming.writers import EstimateWriter, open_writer
from nldob.typing import Discretization, ObserverName
from nldob.units import effort_units

_local = threading.local()


@dataclass(frozen=True)
class Job:
    """One log of a batch and how to estimate it.

    Attributes:
        log: The log's path.
        display: The log as the summary names it.
        name: Its output name.
        output: The output Parquet file.
        robot: The robot's source (URDF path or name), loaded on the worker.
        gain: The observer gain (``None`` for the observers without one).
        observer: The observer's name.
        discretization: The observer's discretization (``None``: its default).
        friction: A friction YAML, or ``None``.
        frame: A frame for the wrench, or ``None``.
        topic: The JointState topic of bags.
        rows: Samples per chunk.
        parameters: What the manifest compares to skip the log (all of the above that shapes the output).
        staging: The run's staging folder (:mod:`nldob.batch.outdir`), where unfinished files are written.
        inputs: Every file the batch reads, which no output may replace.
        extra_joints: ``"ignore"``: drop the log's joints the robot does not have (as ``read_log``).
        clock: How the stamps become times (as ``read_log``).
        options: The higher-order, Kalman and sliding-mode observers' figures (``None``: the defaults).
        variant: The robot's variant (joints locked, subtrees removed, inertias repaired).
        wrench_mode: With ``frame``: ``"full"`` (the 6-D wrench) or ``"force"`` (the force alone).
    """

    log: str
    display: str
    name: str
    output: str
    robot: str
    gain: float | None
    observer: ObserverName = "ndob"
    discretization: Discretization | None = None
    friction: str | None = None
    frame: str | None = None
    topic: str = "/joint_states"
    rows: int = CHUNK_ROWS
    parameters: dict[str, Any] = field(default_factory=dict)
    staging: str = ""
    inputs: tuple[str, ...] = ()
    extra_joints: ExtraJoints | None = None
    clock: Clock = "auto"
    options: ObserverOptions | None = None
    variant: RobotVariant = field(default_factory=RobotVariant)
    wrench_mode: str = "full"

    def staged(self, suffix: str = "") -> Path:
        """A file of this log in the staging folder (the output's name, then ``suffix``)."""
        folder = Path(self.staging) if self.staging else Path(self.output).parent
        return folder / f"{Path(self.output).name}{suffix}"

    def publish(self, staged: Path) -> Path:
        """Rename the finished ``staged`` file over the output, never over one of the inputs."""
        check_output(self.output, self.inputs)
        os.replace(staged, self.output)
        return Path(self.output)

    def settings(self) -> Settings:
        """How the log is estimated (:class:`nldob.estimation.pipeline.Settings`)."""
        return Settings(
            self.gain,
            self.observer,
            self.discretization,
            self.friction,
            self.frame,
            options=self.options,
            wrench_mode=self.wrench_mode,
        )

    def stream_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`nldob.streaming.stream_estimate` after the log, output and robot."""
        return {
            "gain": self.gain,
            "observer": self.observer,
            "discretization": self.discretization,
            "friction": self.friction,
            "frame": self.frame,
            "topic": self.topic,
            "extra_joints": self.extra_joints,
            "rows": self.rows,
            "clock": self.clock,
            "options": self.options,
            "wrench_mode": self.wrench_mode,
        }

    def metadata(self) -> dict[str, str]:
        """The output's description (Parquet key-value metadata)."""
        return {"parameters": json.dumps(self.parameters, sort_keys=True), "log": self.display}


@dataclass(frozen=True)
class Outcome:
    """What a log came to: its summary row, the manifest record (if it succeeded), the warnings it raised.

    Attributes:
        row: The summary row.
        record: The manifest record, ``None`` for a failure.
        warnings: The warnings issued while estimating it, one line each.
    """

    row: LogSummary
    record: Record | None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class SegmentPlan:
    """A long log cut into segments, and what every segment task needs.

    Attributes:
        segments: The segments, in order.
        warmup: The warm-up chosen.
        timeline: The log's timeline (read once, by the plan).
        source: The input's fingerprint.
        notes: How the estimate is made (the stream's notes).
        warnings: Warnings of the planning (gaps).
        start_ns: The epoch of ``t = 0`` in integer nanoseconds (the log's ``start_ns``).
    """

    segments: tuple[Segment, ...]
    warmup: WarmUp
    timeline: Timeline
    source: Fingerprint
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    start_ns: int = 0


@dataclass(frozen=True)
class SegmentPart:
    """A segment's estimate, written to a hidden Parquet beside the output.

    Attributes:
        path: The part file.
        factor: B_i, the contraction over the segment's warm-up (1 for a segment started at row 0).
        peak: largest absolute estimate per joint over the segment's rows.
        squares: Sum of (d̂ / peak)^2 per joint over them (:func:`nldob.estimation.peaks.accumulate_squares`).
        warnings: Warnings raised by the segment.
    """

    path: str
    factor: float
    peak: tuple[float, ...]
    squares: tuple[float, ...]
    warnings: tuple[str, ...] = ()


def robot_for(source: str, variant: RobotVariant | None = None) -> RobotModel:
    """The robot of ``source`` as ``variant``, loaded once per worker thread (a stream changes its friction)."""
    variant = variant if variant is not None else RobotVariant()
    cache: dict[tuple[str, RobotVariant], RobotModel] | None = getattr(_local, "robots", None)
    if cache is None:
        cache = _local.robots = {}
    if (source, variant) not in cache:
        cache[source, variant] = load_variant(source, variant)
    return cache[source, variant]


def estimate_file(job: Job) -> Outcome:
    """Estimate one log into its Parquet output; a failure becomes a ``failed`` row."""
    error: Exception | None = None
    with _warnings_as_lines(job) as lines:
        try:
            source = Fingerprint.of(Path(job.log))
            robot = robot_for(job.robot, job.variant)
            staged = job.staged()
            check_output(job.output, job.inputs)  # before the long part
            result = stream_estimate(
                job.log, staged, robot, metadata=job.metadata(), inputs=job.inputs, **job.stream_options()
            )
            output = Fingerprint.of(job.publish(staged))
        except Exception as caught:  # any error of one log is that log's failure
            error = caught
    if error is not None:
        return failure(job, error, lines)
    row = _ok(job, result.samples, result.end - result.start, result.peak, result.rms, None)
    return Outcome(row, Record(job.name, job.parameters, source, output, row.as_dict()), tuple(lines))


def plan_segments(job: Job, count: int, tolerance: float) -> SegmentPlan | Outcome:
    """Cut the log into ``count`` segments with the warm-up for ``tolerance``; a bad log's ``failed`` outcome."""
    error: Exception | None = None
    with _warnings_as_lines(job) as lines:
        try:
            source = Fingerprint.of(Path(job.log))
            robot = robot_for(job.robot, job.variant)
            with open_stream(
                job.log, robot, job.settings(), job.topic, job.extra_joints, job.rows, clock=job.clock
            ) as stream:
                warmup = warm_up(robot, stream.observer, stream.observer.dt, tolerance)
                segments = plan(stream.log, stream.timeline.samples, count, warmup.seconds)
                timeline, notes, start_ns = stream.timeline, stream.notes, stream.log.start_ns
        except Exception as caught:  # the log's failure, reported by the stitch
            error = caught
    if error is not None:
        return failure(job, error, lines)
    return SegmentPlan(tuple(segments), warmup, timeline, source, notes, tuple(lines), start_ns)


def estimate_segment(job: Job, segment_plan: SegmentPlan | Outcome, index: int) -> SegmentPart | None:
    """Estimate one segment from its warm-up start into ``.NAME.part-INDEX.parquet``; B_i on the way.

    ``None`` when the plan failed or has fewer segments (a log shorter than the segments asked for).
    """
    if isinstance(segment_plan, Outcome) or index >= len(segment_plan.segments):
        return None
    segment = segment_plan.segments[index]
    robot = robot_for(job.robot, job.variant)
    part = job.staged(f".part-{index}.parquet")
    nv = robot.nv
    peak, squares, factor = np.zeros(nv), np.zeros(nv), 1.0
    with _warnings_as_lines(job) as lines:
        with open_stream(
            job.log,
            robot,
            job.settings(),
            job.topic,
            job.extra_joints,
            job.rows,
            segment_plan.timeline,
            clock=job.clock,
        ) as stream:
            wrenches = WrenchWarnings(robot, job.frame, job.wrench_mode) if job.frame is not None else None
            previous: tuple[float, np.ndarray] | None = None
            with (
                atomic_path(part) as temporary,
                _closing(
                    open_writer(
                        temporary,
                        ".parquet",
                        robot.dof_names,
                        job.frame,
                        segment.stop - segment.start,
                        effort_units=effort_units(robot),
                    )
                ) as writer,
            ):
                for chunk in estimate_chunks(stream, segment.first, segment.stop):
                    rows = np.arange(chunk.offset, chunk.offset + len(chunk.log))
                    if segment.first > 0:  # the warm-up's steps, first + 1 .. start
                        for k in np.flatnonzero(rows <= segment.start):
                            here = (float(chunk.log.t[k]), chunk.log.position[k])
                            if previous is not None:
                                dt = here[0] - previous[0]
                                factor *= step_factor(stream.observer, robot, previous[1], here[1], dt)
                            previous = here
                    keep = rows >= segment.start
                    if not keep.any():
                        continue
                    kept = chunk if keep.all() else _rows(chunk, keep)
                    wrench = None if wrenches is None else wrenches(kept)
                    writer.write(kept.log.t, kept.external_effort, wrench)
                    peak, squares = accumulate_squares(peak, squares, kept.external_effort)
            if wrenches is not None:
                wrenches.warn()
    return SegmentPart(str(part), factor, tuple(peak.tolist()), tuple(squares.tolist()), tuple(lines))


def stitch_segments(job: Job, segment_plan: SegmentPlan | Outcome, results: list[SegmentPart | None]) -> Outcome:
    """Join the parts into the output, compute each segment's bound, delete the parts (or pass a failed plan on)."""
    if isinstance(segment_plan, Outcome):
        return segment_plan
    segments = list(segment_plan.segments)
    parts = [part for part in results if part is not None]
    try:
        norms = _norms_at(job, segments, parts)
        beta = bounds(segments, [part.factor for part in parts], norms)
        described = [{**vars(s), "factor": p.factor, "bound": b} for s, p, b in zip(segments, parts, beta, strict=True)]
        metadata = {
            **{f"nldob.{key}": value for key, value in job.metadata().items()},
            "nldob.notes": "\n".join(segment_plan.notes),
            "nldob.segments": json.dumps(described),
            "nldob.warmup": json.dumps(vars(segment_plan.warmup)),
            "nldob.start_ns": str(segment_plan.start_ns),
        }
        staged = job.staged()
        with atomic_path(staged, job.inputs) as temporary:
            writer: pq.ParquetWriter | None = None
            for part in parts:
                source = pq.ParquetFile(part.path)
                if writer is None:
                    writer = pq.ParquetWriter(temporary, source.schema_arrow.with_metadata(metadata))
                for batch in source.iter_batches():
                    writer.write_batch(batch)
            if writer is not None:
                writer.close()
        output = Fingerprint.of(job.publish(staged))
    except Exception as error:  # a failure of this log only
        return failure(job, error, [])
    finally:
        for part in parts:
            Path(part.path).unlink(missing_ok=True)
    timeline = segment_plan.timeline
    peak, squares = combine_squares(np.array([part.peak for part in parts]), np.array([part.squares for part in parts]))
    rms = root_mean_square(peak, squares, timeline.samples)
    row = _ok(job, timeline.samples, timeline.end - timeline.start, peak, rms, max(beta))
    lines = [*segment_plan.warnings, *(line for part in parts for line in part.warnings)]
    record = Record(job.name, job.parameters, segment_plan.source, output, row.as_dict())
    return Outcome(row, record, tuple(dict.fromkeys(lines)))


def failure(job: Job, error: BaseException, lines: list[str] | tuple[str, ...] = ()) -> Outcome:
    """The ``failed`` row of ``job``: the error's first line (its type for errors that are not the library's)."""
    text = str(error).strip().splitlines()[0] if str(error).strip() else ""
    from_library = type(error).__module__.startswith("nldob")
    reason = text if from_library and text else f"{type(error).__name__}: {text}".rstrip(": ")
    return Outcome(LogSummary(job.display, "failed", error=reason), None, tuple(lines))


def _ok(job: Job, samples: int, duration: float, peak: np.ndarray, rms: np.ndarray, bound: float | None) -> LogSummary:
    return LogSummary(
        job.display, "ok", samples, duration, "", tuple(peak.tolist()), tuple(rms.tolist()), bound, job.output
    )


def _rows(chunk: EstimatedChunk, keep: np.ndarray) -> EstimatedChunk:
    """The chunk cut to its rows where ``keep`` (a suffix of its rows)."""
    a = int(np.argmax(keep))
    log = chunk.log
    cut = JointLog(
        log.t[a:], log.position[a:], log.velocity[a:], log.effort[a:], log.joint_names, log.source, log.notes
    )
    return EstimatedChunk(chunk.offset + a, cut, chunk.external_effort[a:])


def _norms_at(job: Job, segments: list[Segment], parts: list[SegmentPart]) -> list[float]:
    """The 2-norm of the stitched estimate at each segment's warm-up start (0 for segment 0)."""
    norms = []
    for segment in segments:
        if segment.index == 0 or segment.first == 0:
            norms.append(0.0)
            continue
        holder = max(i for i, other in enumerate(segments[: segment.index]) if other.start <= segment.first)
        row = segment.first - segments[holder].start
        table = pq.ParquetFile(parts[holder].path)
        names = [name for name in table.schema_arrow.names if name.startswith("external_effort.")]
        values = _row_of(table, names, row)
        norms.append(float(np.linalg.norm(values)))
    return norms


def _row_of(table: pq.ParquetFile, names: list[str], row: int) -> np.ndarray:
    offset = 0
    for batch in table.iter_batches(columns=names):
        if row < offset + batch.num_rows:
            return np.array([batch.column(name)[row - offset].as_py() for name in names])
        offset += batch.num_rows
    raise IndexError(f"row {row} beyond {offset} rows")


@contextlib.contextmanager
def _closing(writer: EstimateWriter) -> Iterator[EstimateWriter]:
    """Close the writer when the block completes, abort it if the block raises."""
    try:
        yield writer
    except BaseException:
        writer.abort()
        raise
    writer.close()


@contextlib.contextmanager
def _warnings_as_lines(job: Job) -> Iterator[list[str]]:
    """Collect the warnings issued inside as one line each, ``LOG: message``."""
    lines: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield lines
        finally:
            lines.extend(dict.fromkeys(f"{job.display}: {w.message}" for w in caught))
