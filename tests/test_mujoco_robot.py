"""Tests of nldob.apps.validation.mujoco_robot: MuJoCo's dynamics of the same URDF agree with Pinocchio's.

MuJoCo shares no code with Pinocchio, so agreement of the inertia, the bias force, the damping and
the truth J^T f at random states checks both the coordinate conversion and nldob's model.
Skipped (but for the missing-extra message) when the optional ``validate`` extra is not installed.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import nldob
from nldob.apps.validation.crosscheck import SCENARIOS
from nldob.apps.validation.mujoco_robot import MujocoRobot, import_mujoco

FIXED = ("ur5", "panda", "double_pendulum_continuous")


def test_missing_mujoco_names_the_extra(monkeypatch):
    """Without MuJoCo the bridge raises ImportError naming the 'validate' extra."""
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"nldob\[validate\]"):
        import_mujoco()


@pytest.mark.parametrize("name", FIXED)
def test_fixed_base_dynamics_agree(mujoco, name):
    """MuJoCo's M, qfrc_bias and joint damping equal Pinocchio's D, C v + G and F at random states."""
    robot = nldob.load_robot(name)
    sim = MujocoRobot(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        scale = np.abs(robot.inertia(q)).max()
        # Different algorithms (MuJoCo's composite rigid body vs Pinocchio's CRBA) in float64: round-off only.
        np.testing.assert_allclose(sim.inertia(q), robot.inertia(q), rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(
            sim.nonlinear_effects(q, v), robot.nonlinear_effects(q, v), rtol=1e-10, atol=1e-10 * scale
        )
        np.testing.assert_allclose(sim.friction(v, q), robot.friction(v), rtol=1e-12, atol=1e-15)


def test_urdf_damping_is_carried(mujoco):
    """MuJoCo reads the Panda's <dynamics damping> (0.003 arm; fingers locked); a friction override is copied too."""
    robot = nldob.load_robot("panda")
    np.testing.assert_array_equal(MujocoRobot(robot).model.dof_damping, robot.viscous)
    robot.set_friction(viscous={"panda_joint4": 0.5})
    assert MujocoRobot(robot).model.dof_damping[3] == 0.5


def test_floating_base_conversion(mujoco):
    """Solo12 on a free joint: quaternion order and velocity frames converted, so M and the bias agree.

    The naive mapping (MuJoCo's qvel taken as Pinocchio's tangent) must not agree, or the test
    would not be sensitive to the conversion.
    """
    robot = nldob.load_robot("solo12", floating_base=True)
    sim = MujocoRobot(robot)
    assert sim.model.nq == robot.nq and sim.model.nv == robot.nv
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        qpos, qvel = sim.to_mujoco(q, v)
        np.testing.assert_allclose(qpos[3:7], q[[6, 3, 4, 5]])  # (w, x, y, z)
        back_q, back_v = sim.to_pinocchio(qpos, qvel)
        np.testing.assert_allclose(back_q, q, atol=1e-15)
        np.testing.assert_allclose(back_v, v, atol=1e-14)
        D = robot.inertia(q)
        np.testing.assert_allclose(sim.inertia(q), D, rtol=0, atol=1e-11 * np.abs(D).max())
        np.testing.assert_allclose(sim.nonlinear_effects(q, v), robot.nonlinear_effects(q, v), rtol=1e-10, atol=1e-10)
        sim.data.qpos[:], sim.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(sim.model, sim.data)
        M_naive = sim.full_inertia(sim.data)  # MuJoCo's qvel coordinates, no T
        assert np.abs(M_naive - D).max() > 1e-3


def test_truth_is_what_mujoco_applies(mujoco):
    """The truth J^T f equals MuJoCo's own response to xfrc_applied: M (qacc_push - qacc_free)."""
    for name, floating in (("ur5", False), ("solo12", True)):
        robot = nldob.load_robot(name, floating_base=floating)
        sim = MujocoRobot(robot)
        scenario = SCENARIOS[name]
        rng = np.random.default_rng(5)
        q, v = robot.random_configuration(rng), rng.normal(size=robot.nv)
        data = sim.data
        data.qpos[:], data.qvel[:] = sim.to_mujoco(q, v)
        body, point, force = sim.body_id(scenario.body), np.array(scenario.point), np.array([3.0, -2.0, 5.0])
        mujoco.mj_forward(sim.model, data)
        free = data.qacc.copy()
        truth = sim.push_torque(data, body, point, force, q)
        sim.apply_push(data, body, point, force)
        mujoco.mj_forward(sim.model, data)
        pushed = sim.full_inertia(data) @ (data.qacc - free)
        # Two LDL solves of a matrix with condition number <= 1e6: relative round-off below 1e-9.
        np.testing.assert_allclose(sim.generalized_force(q, pushed), truth, rtol=1e-8, atol=1e-9 * np.abs(truth).max())
