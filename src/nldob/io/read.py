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
"""

from __future__ import annotations

import os
import warnings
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
    log = open_chunks(file, joints, name, extra_joints, topic, in_memory=True, clock=clock).read()  # chunks, joined
    if robot is not None:
        warn_outside_limits(log, robot)
    return log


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
