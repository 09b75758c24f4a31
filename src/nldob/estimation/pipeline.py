r"""The log-to-estimate pipeline: log -> robot -> observer -> joint estimate -> wrench.

:func:`estimate_log` runs an observer over a recorded :class:`~nldob.io.log.JointLog`
aligned to the robot, with the real time step of every sample
(``update(q_k, v_k, tau_k, dt=t_k - t_{k-1})``), so irregular sampling is
handled; the observer's nominal ``dt`` is the median step. A step longer
than :data:`GAP_FACTOR` times the median is a gap: the observer steps over
it, and a :class:`~nldob.exceptions.LogWarning` says where. An identified
friction model (:mod:`nldob.friction`) replaces the robot's viscous and
Coulomb friction for the run, and its offsets :math:`o` are removed from the
logged effort (:math:`\tau - o`), since the model is
:math:`D\ddot q + C\dot q + G + b\dot q + f_c\,\mathrm{sgn}(\dot q) + o = \tau + d`.
With a frame, the joint estimate is turned into the wrench at that frame
(:func:`nldob.wrench.contact_wrench_result`), with the samples where it is damped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from nldob.bandwidth import observer_gain
from nldob.exceptions import InvalidParameterError, LogWarning, NonFiniteError
from nldob.friction import FrictionModel, load_friction
from nldob.io.log import JointLog, check_aligned
from nldob.model import RobotModel
from nldob.observers import Observer, registry
from nldob.observers.registry import GAINLESS as GAINLESS
from nldob.observers.registry import ObserverOptions as ObserverOptions
from nldob.tare import TareInterval
from nldob.tare import tare as measure_tare
from nldob.timing import VelocityScheme
from nldob.typing import Discretization, Mask, Matrix, ObserverName, Vector
from nldob.units import effort_units
from nldob.wrench import contact_wrench_result, frame_id

#: The observers by their command-line name (:data:`nldob.observers.registry.OBSERVERS`).
OBSERVERS: tuple[ObserverName, ...] = tuple(registry.OBSERVERS)  # type: ignore[arg-type]
#: A time step longer than this many median steps is reported as a gap.
GAP_FACTOR = 5.0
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


@contextlib.contextmanager
def observer_for_log(
    robot: RobotModel,
    friction: FrictionModel | None,
    gain: float | None,
    nominal: float,
    observer: ObserverName,
    discretization: Discretization | None,
    velocity: VelocityScheme,
    notes: list[str],
    options: ObserverOptions | None = None,
) -> Iterator[Observer]:
    """The observer of a log's run, with ``friction`` (if any) in ``robot`` until the block ends.

    The friction model's viscous and Coulomb terms replace the robot's for the
    run and are restored after it, whatever happens; what was used is appended
    to ``notes`` (the model, the observer's ``repr``, the median step and the
    velocity scheme). :func:`estimate_log` and the streaming path
    (:func:`nldob.streaming.open_stream`) both run in this block.
    """
    saved = robot.viscous, robot.coulomb
    try:
        if friction is not None:
            friction.apply(robot)
            notes.append(
                f"friction from the model of {friction.robot or 'a file'} for {', '.join(friction.joint_names)}"
            )
        estimator = make_observer(robot, gain, nominal, observer, discretization, velocity=velocity, options=options)
        notes.append(f"{estimator!r}; dt per sample from t (median {nominal:.6g} s); velocity {velocity}")
        yield estimator
    finally:
        robot.set_friction(viscous=saved[0], coulomb=saved[1])


def nominal_step(log: JointLog) -> float:
    """The observer's nominal time step for ``log``: the median step (1 ms for a one-sample log)."""
    steps = log.steps
    return float(np.median(steps)) if len(steps) else 1e-3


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
) -> Estimate:
    """Estimate the external joint torques (and the wrench at ``frame``) over a log.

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

    Returns:
        The estimate, one row per log sample.

    Raises:
        LogFormatError: The log is not aligned to the robot.
        InvalidParameterError: Unknown observer, discretization or frame, bad gain.
    """
    check_aligned(log, robot.dof_names, robot.name)
    if frame is not None:
        frame_id(robot, frame)  # fail before the long part
    model = load_friction(friction) if isinstance(friction, (str, os.PathLike)) else friction
    steps = log.steps
    nominal = nominal_step(log)
    _warn_gaps(log, steps, nominal)
    effort = log.effort if model is None else log.effort - model.offsets(robot)
    notes = list(log.notes)
    scheme = log.velocity_scheme if velocity is None else velocity
    with observer_for_log(robot, model, gain, nominal, observer, discretization, scheme, notes, options) as estimator:
        external = _run(estimator, log, effort, steps, progress)
    if tare is not None:
        if gain is None and tare == "auto":
            raise InvalidParameterError(
                f"tare='auto' skips the observer's start-up, which the {observer} observer's figures do not give "
                "as one time constant: pass the interval (t0, t1)"
            )
        slowest_hz = math.inf if gain is None else observer_gain(robot, observer, gain=gain, dt=nominal).range_hz[0]
        measured = measure_tare(log.t, external, log.velocity, tare, settle=5.0 / (2.0 * math.pi * slowest_hz))
        external = measured.apply(external)
        notes.append(measured.describe(robot.dof_names))
    estimate = Estimate(
        log.t.copy(),
        external,
        tuple(robot.dof_names),
        notes=tuple(notes),
        start_ns=log.start_ns,
        effort_units=effort_units(robot),
    )
    if frame is None:
        return estimate
    result = contact_wrench_result(robot, log.position, external, frame)
    wrench = np.asarray(result.wrench)
    return dataclasses.replace(
        estimate, frame=frame, wrench=wrench, singular=result.singular, sigma_min=result.sigma_min
    )


def _run(estimator: Observer, log: JointLog, effort: Matrix, steps: Vector, progress: Progress | None) -> Matrix:
    n = len(log)
    out = np.empty((n, log.position.shape[1]))
    every = max(1, -(-n // 200))  # at most 200 calls
    estimator.reset()
    for k in range(n):
        dt = None if k == 0 else float(steps[k - 1])
        try:
            out[k] = estimator.update(log.position[k], log.velocity[k], effort[k], dt=dt)
        except NonFiniteError as error:  # an overflow: name the log's sample
            raise NonFiniteError(f"{log.source}: sample {k} (t = {log.t[k]:.6g} s): {error}") from error
        if progress is not None and ((k + 1) % every == 0 or k + 1 == n):
            progress(k + 1, n)
    return out


def _warn_gaps(log: JointLog, steps: Vector, nominal: float) -> None:
    gaps = np.flatnonzero(steps > GAP_FACTOR * nominal)
    if gaps.size:
        k = int(gaps[0])
        warnings.warn(
            f"{log.source}: {gaps.size} gap(s) in time, the first of {steps[k]:.4g} s after t = {log.t[k]:.6g} s "
            f"(sample {k}; {steps[k] / nominal:.0f} times the median step {nominal:.4g} s); "
            "the observer steps over it with the real time step",
            LogWarning,
            stacklevel=3,
        )
