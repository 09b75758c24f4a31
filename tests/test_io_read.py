"""Tests of nldob.io.read.read_log: format dispatch and checks against the robot."""

from __future__ import annotations

import numpy as np
import pytest
from _logs import joint_state_csv, messages_from, sines, write_bag
from _robots import robot

import nldob
from nldob.exceptions import LogFormatError, LogWarning


def test_dispatch_by_extension(tmp_path):
    """CSV, NPZ, ROS 1 and ROS 2 bags of the same samples read to the same aligned log; start_ns 0 or the stamp."""
    ur5 = robot("ur5")
    t, q, v = sines(30, 6)
    paths = [
        joint_state_csv(tmp_path / "a.csv", t, ur5.dof_names, q, v, -q),
        write_bag(tmp_path / "a.bag", messages_from(t, ur5.dof_names, q, v, -q, 10**18), version=1),
        write_bag(tmp_path / "a_ros2", messages_from(t, ur5.dof_names, q, v, -q, 10**18), version=2, storage="mcap"),
    ]
    np.savez(tmp_path / "a.npz", t=t, position=q, velocity=v, effort=-q, joint_names=np.array(ur5.dof_names))
    paths.append(tmp_path / "a.npz")
    for path in paths:
        log = nldob.read_log(path, ur5)
        assert log.joint_names == ur5.dof_names
        np.testing.assert_allclose(log.position, q, rtol=0, atol=0)
        np.testing.assert_allclose(log.t, t, atol=1e-9)  # bags: whole nanoseconds
        assert log.start_ns == (0 if path.suffix in (".csv", ".npz") else 10**18)  # a bag's first stamp


def test_without_robot_keeps_the_log_order(tmp_path):
    """Without a robot the log's own joints and order are kept."""
    t, q, v = sines(5, 2)
    log = nldob.read_log(joint_state_csv(tmp_path / "a.csv", t, ["b", "a"], q, v, q))
    assert log.joint_names == ("b", "a")


def test_continuous_joints_through_the_estimate(tmp_path):
    """A double pendulum with continuous joints, logged as wrapped angles, is estimated like its unwrapped log."""
    pendulum = robot("double_pendulum_continuous")
    t = np.arange(0, 1.0, 1e-3)
    angle = np.column_stack([4.0 * t + 2.5, -3.0 * t])  # joint 1 passes pi
    wrapped = np.angle(np.exp(1j * angle))
    effort = np.column_stack([np.sin(t), np.cos(t)])
    velocity = np.tile([4.0, -3.0], (len(t), 1))
    log = nldob.read_log(
        joint_state_csv(tmp_path / "p.csv", t, pendulum.dof_names, wrapped, velocity, effort), pendulum
    )
    result = nldob.estimate_log(log, pendulum, gain=5.0)
    reference = nldob.NonlinearDisturbanceObserver(pendulum, gain=5.0).estimate(angle, velocity, effort)
    np.testing.assert_allclose(result.external_effort, reference, atol=1e-9)  # the angle enters as (cos, sin)


def test_positions_outside_the_limits_warn(tmp_path):
    """A position far outside the URDF's limits raises a LogWarning that asks whether the log is of another robot."""
    panda = robot("panda")
    t, q, v = sines(10, panda.nv)
    q[:, 3] = 1.0  # panda_joint4 is limited to [-3.07, -0.07]
    with pytest.warns(LogWarning, match="position of 'panda_joint4' is 1 .* is this a log of another robot"):
        nldob.read_log(joint_state_csv(tmp_path / "p.csv", t, panda.dof_names, q, v, q), panda)


def test_errors(tmp_path):
    """Unknown extensions, missing files and floating-base robots are refused with one line."""
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(LogFormatError, match=r"unknown log format '\.txt'"):
        nldob.read_log(tmp_path / "a.txt", robot("ur5"))
    with pytest.raises(FileNotFoundError, match="log file not found"):
        nldob.read_log(tmp_path / "none.json", robot("ur5"))
    with pytest.raises(LogFormatError, match="multi-DoF joints"):
        nldob.read_log(tmp_path / "a.txt", nldob.load_robot("ur5", floating_base=True))
