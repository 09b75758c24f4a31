"""``estimate_many``: every log of the inputs estimated on Dask into one output directory, resumably.

The steps: load the robot once here (to fail early and to choose a gain from a
bandwidth), find the logs (:mod:`nldob.batch.discovery`), skip those the
manifest shows done with the same parameters and unchanged files
(:mod:`nldob.batch.manifest`), run the others on the cluster
(:mod:`nldob.batch.runner`), record each as it completes, and write
``summary.csv`` (:mod:`nldob.batch.summary`). Each log's estimate is
:func:`nldob.streaming.stream_estimate`'s: the numbers of
``nldob estimate`` of that log, bit for bit, in bounded memory; with
``segments > 1`` it is the time-parallel estimate of :mod:`nldob.batch.segments`,
within its reported bound of them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from distributed import Client

from nldob._checks import choice, count
from nldob._version import installed_version
from nldob.bandwidth import observer_gain
from nldob.batch.discovery import discover
from nldob.batch.manifest import MANIFEST, Fingerprint, Manifest
from nldob.batch.outdir import OutputDirectory
from nldob.batch.runner import connect, run_jobs
from nldob.batch.segments import SEGMENTED
from nldob.batch.summary import SUMMARY, BatchSummary, LogSummary, write_summary
from nldob.batch.tasks import Job, Outcome
from nldob.estimation.pipeline import ObserverOptions, make_observer
from nldob.exceptions import InvalidParameterError
from nldob.friction import load_friction
from nldob.io.artefacts import Clock, check_clock
from nldob.io.bag import DEFAULT_TOPIC
from nldob.io.chunks import CHUNK_ROWS
from nldob.io.log import ExtraJoints
from nldob.io.writers import check_output
from nldob.model import RobotModel
from nldob.observers.registry import observer_spec
from nldob.robots import load_robot, load_variant, lock_missing_in
from nldob.typing import BandwidthDirection, Discretization, ObserverName
from nldob.wrench import WRENCH_MODES, frame_id

#: Relative tolerance of the time-parallel warm-up by default.
TOLERANCE = 1e-6
#: Most time-parallel segments per log (each re-runs a warm-up and is a task of its own).
MAX_SEGMENTS = 256
#: Most local worker processes per core of the machine.
WORKERS_PER_CORE = 4


def estimate_many(
    inputs: Sequence[str | os.PathLike[str]],
    robot: str | os.PathLike[str] | RobotModel,
    gain: float | None = None,
    *,
    out: str | os.PathLike[str],
    bandwidth: float | None = None,
    observer: ObserverName = "ndob",
    discretization: Discretization | None = None,
    options: ObserverOptions | None = None,
    friction: str | os.PathLike[str] | None = None,
    frame: str | None = None,
    wrench_mode: str = "full",
    bandwidth_direction: BandwidthDirection = "slowest",
    topic: str = DEFAULT_TOPIC,
    extra_joints: ExtraJoints | None = None,
    clock: Clock = "auto",
    lock_missing: bool = False,
    client: Client | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    segments: int = 1,
    tolerance: float = TOLERANCE,
    rows: int = CHUNK_ROWS,
    progress: Callable[[int, int], None] | None = None,
    report: Callable[[Outcome], None] | None = None,
    note: Callable[[str], None] | None = None,
) -> BatchSummary:
    """Estimate every log of ``inputs`` into ``out/estimates/NAME.parquet``; return the summary.

    Args:
        inputs: Log files, directories (searched recursively) or glob patterns.
        robot: URDF path or robot name (loaded again on each worker; a
            :class:`~nldob.RobotModel` stands for its URDF and its variant, :attr:`~nldob.RobotModel.variant`:
            the joints locked, subtrees removed, inertias repaired; not the friction set on the object).
        gain: The observer gain (or give ``bandwidth``); ``None`` for the Kalman and sliding-mode
            observers, which have none (their figures are in ``options``).
        out: The output directory (created; reruns skip what is done).
        bandwidth: The wanted bandwidth in Hz instead of a gain: the NDOB gain of
            :func:`nldob.gain_for_bandwidth`, or the rate 2 pi f of the momentum and higher-order observers.
        observer: The observer's name (:data:`nldob.observers.registry.OBSERVERS`).
        discretization: The observer's discretization (``None``: its default).
        options: The figures of the higher-order, Kalman and sliding-mode observers (``None``: the
            defaults); those the observer takes are in the manifest's key, so a change of one reruns.
        friction: A friction YAML for every log.
        frame: A frame for the contact wrench (adds ``force.*`` and ``torque.*`` columns).
        wrench_mode: With ``frame``: ``"full"`` (the 6-D wrench) or ``"force"`` (the force alone, moments
            zero), as ``nldob estimate --wrench``.
        bandwidth_direction: With ``bandwidth`` and the NDOB: the direction of D(q) whose cut-off it sets
            (:func:`nldob.gain_for_bandwidth`; the gain it gives is in the manifest's key).
        topic: The JointState topic of bags.
        extra_joints: ``"ignore"``: drop the logs' joints the robot does not have (as ``read_log``).
        clock: How the logs' stamps become times (as ``read_log``).
        lock_missing: Lock the robot's joints that any log lacks at the neutral position
            (:func:`nldob.robots.lock_missing_in`, once for the batch: every log has the same columns).
        client: A ``distributed.Client`` to use (left open).
        scheduler: Address of an existing scheduler, ``tcp://HOST:PORT`` (the cluster is not shut down).
        workers: Processes of the local cluster (default: the machine's cores; at most
            :data:`WORKERS_PER_CORE` per core).
        segments: Time-parallel segments per log (1: sequential, bit for bit ``nldob estimate``;
            at most :data:`MAX_SEGMENTS`; more than 1 only with the observers of
            :data:`nldob.batch.segments.SEGMENTED`, whose error contraction bounds the stitch).
        tolerance: The segments' warm-up makes the initial error decay below this fraction.
        rows: Samples per chunk.
        progress: Called with (logs done, logs in all) as logs complete (skipped ones first).
        report: Called with each log's outcome as it completes (its warnings, its failure).
        note: Called once, before the logs are estimated, with each note of what ``lock_missing`` locked
            (the same for every log; the workers do not repeat it).

    Returns:
        The summary (also written to ``out/summary.csv``); ``exit_code`` is 1 if any log failed.

    Raises:
        InvalidParameterError: Bad arguments or inputs (no log found, two logs with one output name, ...).
        OutputFileError: A file the run would write (``summary.csv``, ``manifest.jsonl``, an estimate) is
            one of its inputs (a log, the URDF, the friction YAML), before anything is written.
        UnknownRobotError, RobotFileError: The robot cannot be loaded.
    """
    model, source = _robot(robot)
    choice("wrench_mode", wrench_mode, WRENCH_MODES)
    chosen = _gain(model, observer, gain, bandwidth, bandwidth_direction)
    figures = _figures(model, observer, chosen, discretization, options)
    if frame is not None:
        frame_id(model, frame)
    segments = count("segments", segments, minimum=1, maximum=MAX_SEGMENTS)
    if segments > 1 and observer not in SEGMENTED:
        raise InvalidParameterError(
            f"segments={segments} needs an observer whose error contraction bounds the stitch "
            f"({', '.join(SEGMENTED)}), not {observer}: give segments=1"
        )
    rows = count("rows", rows, minimum=1)
    if not 0.0 < float(tolerance) < 1.0:
        raise InvalidParameterError(f"tolerance must be in (0, 1), got {tolerance!r}")
    if workers is not None:
        count("workers", workers, minimum=1, maximum=WORKERS_PER_CORE * (os.cpu_count() or 1))
    friction_path = None if friction is None else str(Path(friction).resolve())
    if friction_path is not None:  # as the workers will: a bad file is refused here, not once per log
        load_friction(friction_path).offsets(model)
    logs = discover(inputs, exclude=Path(out))  # a refusal here leaves nothing behind
    if lock_missing:
        before = len(model.notes)
        model = lock_missing_in(model, [log.path for log in logs], topic)
        for line in model.notes[before:]:
            if note is not None:
                note(line)
    variant = model.variant
    parameters: dict[str, Any] = {
        "robot": _content(model.source),
        "gain": chosen,
        "observer": observer,
        "discretization": discretization,
        **({"options": figures} if figures else {}),  # the observer's own figures; old manifests keep matching
        "friction": None if friction_path is None else _content(Path(friction_path)),
        "frame": frame,
        **({"wrench_mode": wrench_mode} if wrench_mode != "full" else {}),  # old manifests keep matching
        "topic": topic,
        "segments": segments,
        "tolerance": float(tolerance) if segments > 1 else None,
        "nldob": installed_version(),
        **({"extra_joints": extra_joints} if extra_joints is not None else {}),  # old manifests keep matching
        **({"clock": check_clock(clock)} if clock != "auto" else {}),
        **({"variant": variant.options()} if variant.options() else {}),
    }
    protected = (*(str(log.path) for log in logs), str(model.source), *([friction_path] if friction_path else []))
    planned = OutputDirectory(out)
    for target in (planned.root / SUMMARY, planned.root / MANIFEST, *(planned.output(log.name) for log in logs)):
        if target.parent.is_dir():  # before anything is made: no file the run writes may be one of its inputs
            check_output(target, protected)
    with contextlib.ExitStack() as stack:
        # A client given or a scheduler's address is connected before the folder is made: a refusal makes nothing.
        dask = None if client is None and scheduler is None else stack.enter_context(connect(client, scheduler))
        directory = stack.enter_context(planned)
        manifest = Manifest(directory.root, protected)
        rows_out: list[LogSummary | None] = [None] * len(logs)
        jobs: list[Job] = []
        places: list[int] = []
        for index, log in enumerate(logs):
            output = directory.output(log.name)
            record = manifest.done(log.name, parameters, log.path, output)
            if record is not None:
                previous = LogSummary.from_dict(record.row)
                rows_out[index] = dataclasses.replace(previous, log=str(log.path), status="skipped")
                continue
            jobs.append(
                Job(
                    str(log.path.resolve()),
                    str(log.path),
                    log.name,
                    str(output.resolve()),
                    source,
                    chosen,
                    observer,
                    discretization,
                    friction_path,
                    frame,
                    topic,
                    rows,
                    parameters,
                    str(directory.staging.resolve()),
                    protected,
                    extra_joints,
                    clock,
                    options,
                    variant,
                    wrench_mode,
                )
            )
            places.append(index)
        finished = len(logs) - len(jobs)
        if progress is not None:
            progress(finished, len(logs))

        def done(position: int, outcome: Outcome) -> None:
            nonlocal finished
            if outcome.record is not None:
                manifest.add(outcome.record)
            rows_out[places[position]] = outcome.row
            finished += 1
            if report is not None:
                report(outcome)
            if progress is not None:
                progress(finished, len(logs))

        if jobs:
            if dask is None:  # a local cluster only when there is work for it
                dask = stack.enter_context(connect(workers=workers or os.cpu_count() or 1))
            run_jobs(dask, jobs, segments, float(tolerance), done)
        summary = BatchSummary(
            tuple(row for row in rows_out if row is not None), tuple(model.dof_names), directory.root / SUMMARY
        )
        write_summary(summary, segmented=segments > 1, inputs=protected)
    return summary


def _robot(robot: str | os.PathLike[str] | RobotModel) -> tuple[RobotModel, str]:
    """The robot loaded here (a RobotModel's variant kept), and the source the workers load (a path made absolute)."""
    if isinstance(robot, RobotModel):
        if robot.floating_base:
            raise InvalidParameterError("joint logs give one angle per joint: a floating-base robot cannot be batched")
        return load_variant(robot.source, robot.variant), str(Path(robot.source).resolve())
    model = load_robot(robot)
    text = os.fspath(robot)
    return model, str(Path(text).resolve()) if Path(text).is_file() else text


def _content(path: Path) -> str:
    """What a parameter file is, for the manifest: the SHA-256 of its content (not its name or time)."""
    try:
        return Fingerprint.of(path).sha256
    except OSError as error:
        raise InvalidParameterError(f"cannot read {path}: {error.strerror or error}") from error


def _gain(
    robot: RobotModel,
    observer: ObserverName,
    gain: float | None,
    bandwidth: float | None,
    direction: BandwidthDirection = "slowest",
) -> float | None:
    """The gain given, or the one for ``bandwidth`` in ``direction`` (:func:`nldob.bandwidth.observer_gain`).

    Exactly one of ``gain`` and ``bandwidth``.

    ``None`` for an observer without a gain (the Kalman and sliding-mode observers), which refuses both.
    """
    spec = observer_spec(observer)
    if not spec.needs_gain:
        if gain is not None or bandwidth is not None:
            raise InvalidParameterError(
                f"the {observer} observer has no gain: give its figures in options, not a gain or bandwidth"
            )
        return None
    return observer_gain(robot, observer, bandwidth, gain=gain, direction=direction).gain


def _figures(
    robot: RobotModel,
    observer: ObserverName,
    gain: float | None,
    discretization: Discretization | None,
    options: ObserverOptions | None,
) -> dict[str, Any]:
    """The figures of ``options`` the observer takes, checked by building it once here, not once per log.

    The observer is built at a 1 ms step with its forward-Euler bound only warned of (the workers build it
    at each log's own step, where the bound is checked as ``nldob estimate`` checks it).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        make_observer(robot, gain, 1e-3, observer, discretization, on_unstable="warn", options=options)
    return (options or ObserverOptions()).for_observer(observer)
