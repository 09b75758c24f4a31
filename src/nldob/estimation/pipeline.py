r"""The one estimation pipeline: source -> robot and observer -> estimate chunks -> sink.

Every entry runs the same three steps:

1. **source**: a :class:`~nldob.estimation.source.LogSource`, a file read by its
   format's reader a chunk at a time or a :class:`~nldob.io.log.JointLog` in
   memory; its timeline gives the observer's nominal ``dt`` (the median step)
   and the gaps (steps longer than :data:`GAP_FACTOR` medians, warned of once);
2. **observer**: :func:`open_estimation` puts an identified friction model
   (:mod:`nldob.friction`) in the robot for the run and builds the observer;
   the model's offsets :math:`o` are removed from the logged effort, since the
   model is :math:`D\ddot q + C\dot q + G + b\dot q + f_c\,\mathrm{sgn}(\dot q) + o = \tau + d`;
3. **estimate**: :func:`estimate_chunks` hands each chunk to the observer's
   block kernel, ``update_block(Q, V, TAU - o, dt)`` with the real step
   :math:`t_k - t_{k-1}` of every sample (irregular sampling and gaps included),
   bit for bit the per-sample ``update`` calls.

The sinks differ by entry: :func:`estimate_log` keeps the rows in memory, tares
them (:mod:`nldob.tare`) and turns them into the wrench at a frame
(:func:`nldob.wrench.contact_wrench_result`); :func:`nldob.streaming.stream_estimate`
writes them as they come; the batch writes Parquet segments.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from nldob import _checks
from nldob.bandwidth import observer_gain
from nldob.estimation.source import LogSource
from nldob.exceptions import InvalidParameterError, NonFiniteError
from nldob.friction import FrictionModel, load_friction
from nldob.io.log import JointLog
from nldob.io.timeline import Timeline
from nldob.model import RobotModel
from nldob.observers import Observer, registry
from nldob.observers.registry import GAINLESS as GAINLESS
from nldob.observers.registry import ObserverOptions as ObserverOptions
from nldob.tare import TareInterval
from nldob.tare import tare as measure_tare
from nldob.timing import VelocityScheme
from nldob.typing import Discretization, Mask, Matrix, ObserverName, Vector
from nldob.units import effort_units
from nldob.wrench import WRENCH_MODES, contact_wrench_result, frame_id

#: The observers by their command-line name (:data:`nldob.observers.registry.OBSERVERS`).
OBSERVERS: tuple[ObserverName, ...] = tuple(registry.OBSERVERS)  # type: ignore[arg-type]
#: ``progress(done, total)``, called as the observer goes through the log.
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Estimate:
    r"""External joint torques over a log, and optionally the wrench at a frame.

    Attributes:
        t: Sample times (N,).
        external_effort: Estimated external joint torque :math:`\hat d` (N, nv).
        joint_names: The robot's ``dof_names``, one per column.
        frame: The frame of ``wrench`` (``None`` if not asked).
        wrench: Force and torque at ``frame``, world-aligned axes (N, 6), or ``None``.
        notes: How the estimate was made (observer, gain, friction, log notes).
        start_ns: The epoch of ``t = 0`` in integer nanoseconds, the log's
            (:attr:`nldob.io.log.JointLog.start_ns`; 0 for CSV and NPZ logs).
        singular: With a wrench, the samples where its damped least squares was active (N,)
            (:func:`nldob.wrench.contact_wrench_result`): damped values, not measurements.
        sigma_min: With a wrench, the smallest singular value of the frame's Jacobian (N,).
        effort_units: The unit of each column of ``external_effort`` (``"N m"`` or ``"N"``),
            or ``()`` when not known.
        sources: The files the estimate was made from (the log's file, the URDF, a friction YAML), as
            :func:`estimate_log` records them: :func:`nldob.write_estimate` never writes over one of them.
        frame_rotation: With a wrench, the frame's orientation in the world at each sample (N, 3, 3)
            (:attr:`nldob.wrench.WrenchResult.rotation`): ROS outputs give the wrench in the frame's axes.
        observable: With a wrench, per sample whether the joints observe each axis ``fx`` ... ``mz`` (N, 6)
            (:attr:`nldob.wrench.WrenchResult.observable`).
        wrench_mode: ``"full"`` (the 6-D wrench) or ``"force"`` (the force alone, :mod:`nldob.wrench`).
    """

    t: Vector
    external_effort: Matrix
    joint_names: tuple[str, ...]
    frame: str | None = None
    wrench: Matrix | None = None
    notes: tuple[str, ...] = field(default=())
    start_ns: int = 0
    singular: Mask | None = None
    sigma_min: Vector | None = None
    effort_units: tuple[str, ...] = ()
    sources: tuple[str, ...] = ()
    frame_rotation: np.ndarray | None = field(default=None, repr=False)
    observable: Mask | None = None
    wrench_mode: str = "full"


def make_observer(
    robot: RobotModel,
    gain: float | None,
    dt: float,
    observer: ObserverName = "ndob",
    discretization: Discretization | None = None,
    on_unstable: Literal["raise", "warn"] = "raise",
    velocity: VelocityScheme = "sampled",
    options: ObserverOptions | None = None,
) -> Observer:
    """The observer named ``observer``: :func:`nldob.observers.registry.make_observer` with ``options``' figures.

    Kept for the callers of the log pipeline's positional form; ``gain`` is the NDOB's ``c``, the momentum
    observer's ``K`` and the higher-order observer's pole (rad/s), ``None`` for the Kalman and sliding-mode
    observers, whose figures come from ``options`` (those the observer takes).

    Raises:
        InvalidParameterError: An unknown observer or discretization, a bad gain or step, missing figures.
    """
    figures = (options or ObserverOptions()).for_observer(observer)
    return registry.make_observer(
        robot,
        observer,
        dt,
        gain=gain if registry.observer_spec(observer).needs_gain else None,  # the log pipeline's gain is unused there
        discretization=discretization,
        velocity=velocity,
        on_unstable=on_unstable,
        **figures,
    )


@dataclass
class Stream:
    """A log opened for estimation and the observer set up for it (see :func:`open_estimation`).

    Attributes:
        log: The log's rows, chunk by chunk.
        timeline: Its times' summary.
        robot: The robot (friction from the model while the stream is open).
        observer: The observer, nominal ``dt`` the median step.
        offsets: Effort offsets removed from the logged effort (``None`` without a friction model).
        frame: The wrench's frame, or ``None``.
        notes: How the estimate is made, as :attr:`Estimate.notes`.
    """

    log: LogSource
    timeline: Timeline
    robot: RobotModel
    observer: Observer
    offsets: Vector | None
    frame: str | None
    notes: tuple[str, ...]


@dataclass
class EstimatedChunk:
    """Consecutive samples of the log and their estimates.

    Attributes:
        offset: Row of the first sample in the log.
        log: The samples.
        external_effort: The estimates (m, nv).
    """

    offset: int
    log: JointLog
    external_effort: Matrix


@dataclass(frozen=True)
class Settings:
    """How a log is estimated: the same settings, with the same meaning, on every entry.

    Attributes:
        gain: The observer gain (``c`` of the NDOB, ``K`` of the momentum observer, the higher-order
            observer's pole in rad/s; ``None`` for the observers whose figures come from ``options``).
        observer: The observer's name (:data:`OBSERVERS`).
        discretization: The observer's discretization (``None``: its default).
        friction: A friction model or its YAML path (:func:`nldob.load_friction`).
        frame: A frame of the robot for the contact wrench, or ``None``.
        velocity: How the log's velocities were obtained (:mod:`nldob.timing`); ``None``: as the reader says.
        options: What the higher-order, Kalman and sliding-mode observers need.
        wrench_mode: ``"full"`` (the 6-D wrench at ``frame``) or ``"force"`` (the force alone).
    """

    gain: float | None
    observer: ObserverName = "ndob"
    discretization: Discretization | None = None
    friction: FrictionModel | str | os.PathLike[str] | None = None
    frame: str | None = None
    velocity: VelocityScheme | None = None
    options: ObserverOptions | None = None
    wrench_mode: str = "full"


@contextlib.contextmanager
def open_estimation(source: LogSource, robot: RobotModel, settings: Settings) -> Iterator[Stream]:
    """The observer of a log's run, with the friction model (if any) in ``robot`` until the block ends.

    The friction model's viscous and Coulomb terms replace the robot's for the
    run and are restored after it, whatever happens; its offsets are removed from
    the logged effort. The notes say what was used: the log's own, the model, the
    observer's ``repr``, the median step and the velocity scheme. Every entry
    (:func:`estimate_log`, :func:`nldob.streaming.stream_estimate`, the batch, the
    contact detector) runs in this block.

    Args:
        source: The log (:meth:`LogSource.open` or :meth:`LogSource.of`).
        robot: The robot; its friction is restored when the block ends.
        settings: The observer and what goes with it.

    Raises:
        InvalidParameterError: Unknown observer, discretization or frame, bad gain, missing figures.
    """
    _checks.choice("wrench_mode", settings.wrench_mode, WRENCH_MODES)
    if settings.frame is not None:
        frame_id(robot, settings.frame)  # fail before the long part
    friction = settings.friction
    model = load_friction(friction) if isinstance(friction, (str, os.PathLike)) else friction
    nominal = source.nominal_step
    scheme = source.velocity_scheme if settings.velocity is None else settings.velocity
    notes = list(source.notes)
    saved = robot.viscous, robot.coulomb
    try:
        if model is not None:
            model.apply(robot)
            notes.append(f"friction from the model of {model.robot or 'a file'} for {', '.join(model.joint_names)}")
        estimator = make_observer(
            robot,
            settings.gain,
            nominal,
            settings.observer,
            settings.discretization,
            velocity=scheme,
            options=settings.options,
        )
        notes.append(f"{estimator!r}; dt per sample from t (median {nominal:.6g} s); velocity {scheme}")
        offsets = None if model is None else model.offsets(robot)
        yield Stream(source, source.timeline, robot, estimator, offsets, settings.frame, tuple(notes))
    finally:
        robot.set_friction(viscous=saved[0], coulomb=saved[1])


def estimate_chunks(
    stream: Stream, first: int = 0, stop: int | None = None, progress: Progress | None = None
) -> Iterator[EstimatedChunk]:
    r"""The estimates of rows ``first .. stop - 1``, the observer reset at row ``first``.

    Each chunk goes through the observer's block kernel in one call,
    ``update_block(Q, V, TAU - o, dt)`` with the real step
    :math:`t_k - t_{k-1}` of every sample (the first of the window has none), which
    equals the per-sample updates bit for bit: the estimate does not depend on how
    the log is cut into chunks. Positions outside the URDF's limits are warned about
    once, as ``read_log`` does. A non-finite estimate names the log's sample.

    Args:
        stream: The log and its observer (:func:`open_estimation`).
        first: Row where the observer starts from its initial estimate.
        stop: Row after the last (``None``: the log's end).
        progress: Called with (rows done, rows in the window) after each chunk.
    """
    estimator, offsets, log = stream.observer, stream.offsets, stream.log
    estimator.reset()
    previous: float | None = None  # the time of the sample before, None at the window's first
    offset, total = first, (stream.timeline.samples if stop is None else stop) - first
    limits_checked = False
    for chunk in log.chunks(first, stop):
        if not limits_checked:
            limits_checked = log.warn_outside_limits(chunk, stream.robot)
        effort = chunk.effort if offsets is None else chunk.effort - offsets
        steps = np.empty(len(chunk))
        steps[1:] = np.diff(chunk.t)
        steps[0] = 1.0 if previous is None else chunk.t[0] - previous  # unused after the reset
        try:
            out = estimator.update_block(chunk.position, chunk.velocity, effort, steps)
        except NonFiniteError:
            _raise_at_sample(stream, chunk, effort, steps, offset)
            raise
        yield EstimatedChunk(offset, chunk, out)
        offset += len(chunk)
        previous = float(chunk.t[-1])
        if progress is not None:
            progress(offset - first, total)


def _raise_at_sample(stream: Stream, chunk: JointLog, effort: Matrix, steps: Vector, offset: int) -> None:
    """Find the chunk's sample whose estimate overflowed (the observer is as before the block) and name it."""
    estimator = stream.observer
    for k in range(len(chunk)):
        try:
            estimator.update(chunk.position[k], chunk.velocity[k], effort[k], dt=None if k == 0 else float(steps[k]))
        except NonFiniteError as error:
            raise NonFiniteError(
                f"{stream.log.source}: sample {offset + k} (t = {chunk.t[k]:.6g} s): {error}"
            ) from error


def _sources(log: JointLog, robot: RobotModel, friction: object) -> tuple[str, ...]:
    """The files an estimate of ``log`` is made from (see :attr:`Estimate.sources`)."""
    files = [log.path, os.fspath(robot.source)]
    if isinstance(friction, str | os.PathLike):
        files.append(os.fspath(friction))
    return tuple(file for file in files if file is not None)


def estimate_log(
    log: JointLog,
    robot: RobotModel,
    gain: float | None,
    observer: ObserverName = "ndob",
    discretization: Discretization | None = None,
    friction: FrictionModel | str | os.PathLike[str] | None = None,
    frame: str | None = None,
    progress: Progress | None = None,
    tare: TareInterval | None = None,
    velocity: VelocityScheme | None = None,
    options: ObserverOptions | None = None,
    wrench_mode: str = "full",
) -> Estimate:
    """Estimate the external joint torques (and the wrench at ``frame``) over a log in memory.

    The log runs through the one pipeline (:func:`open_estimation`, :func:`estimate_chunks`) that
    :func:`nldob.streaming.stream_estimate` runs over a file, so the numbers are the same bit for bit.

    Args:
        log: A log aligned to ``robot`` (:func:`nldob.read_log` with the robot).
        robot: The robot; its friction is restored after the run.
        gain: The observer gain (``c`` of the NDOB, ``K`` of the momentum observer).
        observer: ``"ndob"`` (default), ``"momentum"``, ``"higher_order"``, ``"kalman"`` or ``"sliding_mode"``.
        discretization: The observer's discretization (``None``: its default).
        friction: A friction model or a YAML path (:func:`nldob.load_friction`).
        frame: A frame of the robot for the contact wrench (e.g. ``"tool0"``).
        progress: Called with (samples done, total) during the run.
        tare: Subtract the mean estimate over a still, untouched interval (:mod:`nldob.tare`):
            ``"auto"`` (the first still interval of at least 0.5 s after the observer's start-up,
            five time constants of its slowest direction) or ``(t0, t1)`` in seconds. It removes a
            constant bias only; a pose-dependent one needs the model identified
            (:func:`nldob.identify_dynamics`). What was subtracted is in the notes.
        velocity: How the log's velocities were obtained (:mod:`nldob.timing`); ``None``: the log's own
            ``velocity_scheme`` (``"central_difference"`` where the reader differentiated positions).
        options: What the higher-order, Kalman and sliding-mode observers need (:class:`ObserverOptions`).
        wrench_mode: ``"full"`` (the 6-D wrench at ``frame``) or ``"force"`` (the force alone, moments
            zero: :mod:`nldob.wrench`).

    Returns:
        The estimate, one row per log sample.

    Raises:
        LogFormatError: The log is not aligned to the robot.
        InvalidParameterError: Unknown observer, discretization or frame, bad gain.
    """
    source = LogSource.of(log, robot)
    if tare is not None and gain is None and tare == "auto":
        raise InvalidParameterError(
            f"tare='auto' skips the observer's start-up, which the {observer} observer's figures do not give "
            "as one time constant: pass the interval (t0, t1)"
        )
    settings = Settings(gain, observer, discretization, friction, frame, velocity, options, wrench_mode)
    with open_estimation(source, robot, settings) as stream:
        parts = [chunk.external_effort for chunk in estimate_chunks(stream, progress=progress)]
        notes = list(stream.notes)
        nominal = source.nominal_step
    external = np.concatenate(parts) if parts else np.empty((0, robot.nv))
    if tare is not None:
        slowest_hz = math.inf if gain is None else observer_gain(robot, observer, gain=gain, dt=nominal).range_hz[0]
        measured = measure_tare(log.t, external, log.velocity, tare, settle=5.0 / (2.0 * math.pi * slowest_hz))
        external = measured.apply(external)
        notes.append(measured.describe(robot.dof_names, effort_units(robot)))
    estimate = Estimate(
        log.t.copy(),
        external,
        tuple(robot.dof_names),
        notes=tuple(notes),
        start_ns=log.start_ns,
        effort_units=effort_units(robot),
        sources=_sources(log, robot, friction),
    )
    if frame is None:
        return estimate
    result = contact_wrench_result(robot, log.position, external, frame, mode=wrench_mode)
    wrench = np.asarray(result.wrench)
    return dataclasses.replace(
        estimate,
        frame=frame,
        wrench=wrench,
        singular=result.singular,
        sigma_min=result.sigma_min,
        frame_rotation=result.rotation,
        observable=result.observable,
        wrench_mode=wrench_mode,
    )
