"""``read_log``: any supported log, aligned to a robot's joints and checked against it.

The format is chosen by the extension: ``.csv`` (:mod:`nldob.io.csv`),
``.npz`` (:mod:`nldob.io.npz`), ``.bag`` / ``.db3`` / ``.mcap`` or a ROS 2 bag
directory (:mod:`nldob.io.bag`). Columns come back in the robot's order
(``robot.dof_names``); positions are joint angles, which the observers accept
directly. The log is the concatenation of the chunks of the format's one
reader (:func:`nldob.io.chunked.open_chunks`, :meth:`~nldob.io.chunks.LogChunks.read`).
Positions beyond the URDF's joint limits (by more than
:data:`LIMIT_TOLERANCE`) raise a :class:`~nldob.exceptions.LogWarning`: a log
of another robot with the same joint names would show that way.

Locked joints. A robot loaded with joints locked (``--lock-joint``,
``--lock-missing``, the mimic joints of a built-in robot; its
``locked_joints``) has no column for them, but a log of the real robot often
does (a gripper's fingers). Such columns are not extra joints: they are
dropped without ``--ignore-extra-joints``, with a note naming them, and their
logged positions are checked against the lock (by :func:`read_log` and by the
chunked reading of :class:`nldob.estimation.source.LogSource` alike): a :class:`~nldob.exceptions.LogWarning`
names each joint whose positions leave the locked value by more than
:data:`LOCK_TOLERANCE` (the model's body is then not where the robot's was).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from nldob.exceptions import LogFormatError, LogWarning
from nldob.io.artefacts import Clock
from nldob.io.bag import DEFAULT_TOPIC
from nldob.io.chunked import open_chunks
from nldob.io.log import ExtraJoints, JointLog

if TYPE_CHECKING:
    import pinocchio as pin

#: Slack on the URDF position limits before warning [rad or m]: logged encoders overshoot a little.
LIMIT_TOLERANCE = 0.05
#: Largest distance of a locked joint's logged position from its lock before warning [rad or m].
LOCK_TOLERANCE = 1e-3


class RobotJoints(Protocol):
    """What :func:`read_log` needs of a robot; :class:`nldob.RobotModel` has it (structural typing).

    Attributes:
        name: The robot's name, for messages.
        dof_names: One name per velocity coordinate, in the order the columns are returned.
        accepts_joint_angles: Whether one angle per joint describes a configuration
            (every joint has one degree of freedom).
        model: The Pinocchio model: its ``lowerPositionLimit`` / ``upperPositionLimit``
            of the one-coordinate joints are checked against the logged positions.
    """

    @property
    def name(self) -> str:
        """The robot's name."""

    @property
    def dof_names(self) -> tuple[str, ...]:
        """One name per velocity coordinate."""

    @property
    def accepts_joint_angles(self) -> bool:
        """Whether every joint has one degree of freedom."""

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model."""


def read_log(
    path: str | os.PathLike[str],
    robot: RobotJoints | None = None,
    topic: str = DEFAULT_TOPIC,
    extra_joints: ExtraJoints | None = None,
    clock: Clock = "auto",
) -> JointLog:
    """Read a joint log, with its columns in the robot's joint order.

    Args:
        path: A ``.csv``, ``.npz``, ``.bag``, ``.db3`` or ``.mcap`` file, or a ROS 2 bag directory.
        robot: The robot the log was recorded on, e.g. a :class:`nldob.RobotModel`
            (``None``: keep the log's own joints and order).
        topic: The ``sensor_msgs/JointState`` topic of a bag.
        extra_joints: ``"error"`` or ``"ignore"`` for joints the robot does not have;
            ``None``: ``"ignore"`` for bags (grippers share ``/joint_states``), ``"error"`` for tables.
        clock: How the stamps become times (:mod:`nldob.io.artefacts`): ``"auto"`` rebuilds stamps
            jittered around a robot clock on its ticks (said in the notes), ``"logged"`` keeps them,
            ``"uniform"`` sets t0 + k * (median step). Rows repeating the previous one are dropped always.

    Returns:
        The log; ``log.joint_names == robot.dof_names`` when a robot is given.

    Raises:
        LogFileNotFoundError: No such file.
        LogFormatError: An unknown extension, a malformed file, joints that do not fit the robot,
            NaN, or time that does not increase strictly (the message names the row and column).
    """
    file = Path(path)
    joints: list[str] | None = None
    name = "the robot"
    if robot is not None:
        if not robot.accepts_joint_angles:
            raise LogFormatError(
                f"{robot.name} has multi-DoF joints (a floating base?); joint logs give one angle per joint"
            )
        joints, name = list(robot.dof_names), robot.name
    present: dict[str, float] = {}
    if robot is not None:
        extra_joints, present = check_locked_columns(file, robot, topic, extra_joints, clock)
    log = open_chunks(file, joints, name, extra_joints, topic, in_memory=True, clock=clock).read()  # chunks, joined
    if present:
        log = dataclasses.replace(log, notes=with_locked_note(log.notes, present, name))
    if robot is not None:
        warn_outside_limits(log, robot)
    return log


def locked_joints(robot: RobotJoints | None) -> dict[str, float]:
    """The joints ``robot`` has locked, with their values (its ``locked_joints``; none for another object)."""
    locks = getattr(robot, "locked_joints", None)
    return {str(joint): float(value) for joint, value in dict(locks or {}).items()}


def check_locked_columns(
    path: str | os.PathLike[str],
    robot: RobotJoints,
    topic: str = DEFAULT_TOPIC,
    extra_joints: ExtraJoints | None = None,
    clock: Clock = "auto",
) -> tuple[ExtraJoints | None, dict[str, float]]:
    """The log's columns of joints ``robot`` has locked, checked against their locks; how to read the rest.

    The one rule of both readings (:func:`read_log` and the chunked
    :class:`nldob.estimation.source.LogSource`): the locked columns are read on their own, chunk by
    chunk, and warned of where they leave their locks (:func:`check_locked`); the robot's joints are
    then read without them, so that they are not extra joints (``"ignore"`` when they are all the log
    has beyond the robot's).

    Returns:
        The ``extra_joints`` to read the robot's joints with, and the locked joints in the log with
        their locked values (in the log's order; empty when there are none).
    """
    locks = locked_joints(robot)
    if not locks:
        return extra_joints, {}
    names = open_chunks(path, None, robot.name, "ignore", topic).joint_names
    present = {joint: locks[joint] for joint in names if joint in locks and joint not in robot.dof_names}
    if not present:
        return extra_joints, {}
    chunks = open_chunks(path, list(present), robot.name, "ignore", topic, clock=clock).chunks(None)
    check_locked(chunks, present, robot.name)
    if extra_joints != "ignore" and all(name in robot.dof_names or name in present for name in names):
        extra_joints = "ignore"
    return extra_joints, present


def with_locked_note(notes: tuple[str, ...], present: dict[str, float], robot_name: str) -> tuple[str, ...]:
    """``notes`` with the note of the dropped locked columns instead of the reader's "ignored joints" one."""
    selection = f"ignored joints that {robot_name} does not have: {', '.join(present)}"
    return (*(note for note in notes if note != selection), locked_note(present, robot_name))


def locked_note(locks: dict[str, float], robot_name: str) -> str:
    """The note of the columns dropped because ``robot_name`` has those joints locked."""
    shown = ", ".join(f"{joint} (locked at {value:g})" for joint, value in locks.items())
    return f"dropped the columns of joints {robot_name} has locked: {shown}"


def check_locked(chunks: Iterable[JointLog], locks: dict[str, float], robot_name: str) -> None:
    """Warn (``LogWarning``) of each joint of ``locks`` whose logged positions in ``chunks`` leave its lock.

    One warning per joint, after the last chunk: the first sample farthest from the lock (in the chunk
    where it is farthest) and how many samples are more than :data:`LOCK_TOLERANCE` away.
    """
    worst: dict[str, tuple[float, float, float, str]] = {}  # joint: distance, value, time, source
    count = dict.fromkeys(locks, 0)
    for chunk in chunks:
        for joint, value in locks.items():
            column = chunk.position[:, chunk.joint_names.index(joint)]
            away = np.abs(column - value)
            count[joint] += int((away > LOCK_TOLERANCE).sum())
            k = int(np.argmax(away)) if away.size else 0
            if away.size and away[k] > worst.get(joint, (LOCK_TOLERANCE,))[0]:
                worst[joint] = (float(away[k]), float(column[k]), float(chunk.t[k]), chunk.source)
    for joint, (_, logged, t, source) in worst.items():
        warnings.warn(
            f"{source}: joint {joint!r} is locked at {locks[joint]:g} in {robot_name}, but the log has it at "
            f"{logged:.4g} at t = {t:.4g} s ({count[joint]} samples more than {LOCK_TOLERANCE:g} away); "
            "lock it where the robot was (--lock-joint; a mimic follows its leader)",
            LogWarning,
            stacklevel=3,
        )


def warn_outside_limits(log: JointLog, robot: RobotJoints) -> None:
    """Warn (``LogWarning``, once) of the first joint whose logged positions leave the URDF's limits."""
    model = robot.model
    for joint in list(model.joints)[1:]:
        if joint.nq != 1:
            continue  # continuous joints have no limit
        lower, upper = float(model.lowerPositionLimit[joint.idx_q]), float(model.upperPositionLimit[joint.idx_q])
        column = log.position[:, joint.idx_v]
        outside = np.flatnonzero((column < lower - LIMIT_TOLERANCE) | (column > upper + LIMIT_TOLERANCE))
        if outside.size:
            k = int(outside[0])
            warnings.warn(
                f"{log.source}: position of {robot.dof_names[joint.idx_v]!r} is {column[k]:.4g} "
                f"at t = {log.t[k]:.4g} s, "
                f"outside {robot.name}'s limits [{lower:.4g}, {upper:.4g}] ({outside.size} samples); "
                "is this a log of another robot?",
                LogWarning,
                stacklevel=3,
            )
            return
