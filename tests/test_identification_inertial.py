"""Tests of nldob.inertial and .payload: the ten parameters, consistency, and a payload at a frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob import inertial
from nldob.exceptions import InvalidParameterError, UnknownRobotError
from nldob.payload import make_payload

GRAVITY = 9.81


def _body(rng: np.random.Generator) -> pin.Inertia:
    """A random consistent body: a box of random mass and sides, placed at random."""
    box = pin.Inertia.FromBox(rng.uniform(0.1, 5.0), *rng.uniform(0.02, 0.5, 3))
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.2, size=3)).act(box)


def test_transform_is_pinocchios_placement(rng):
    """transform(X) @ pi equals the parameters of pinocchio's X.act(body), for random bodies and placements."""
    for _ in range(20):
        body, placement = _body(rng), pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        moved = inertial.transform(placement) @ inertial.parameters(body)
        np.testing.assert_allclose(moved, inertial.parameters(placement.act(body)), rtol=1e-12, atol=1e-12)


def test_consistency_is_the_triangle_inequality(rng):
    """J(pi) is positive definite for real bodies and not for a negative mass or broken triangle inequality."""
    for _ in range(20):
        assert inertial.consistency_margin(inertial.parameters(_body(rng))) > 0
    broken = inertial.parameters(pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.3])))  # 0.3 > 0.1 + 0.1
    assert inertial.consistency_margin(broken) < 0
    negative = inertial.parameters(pin.Inertia(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.1])))
    negative[0] = -1.0
    assert inertial.consistency_margin(negative) < 0
    fixed = inertial.nearest_consistent(broken)
    assert inertial.consistency_margin(fixed) > 0
    good = inertial.parameters(_body(rng))
    np.testing.assert_array_equal(inertial.nearest_consistent(good), good)  # already consistent: unchanged
    with pytest.raises(InvalidParameterError, match="mass must be positive"):
        inertial.inertia(negative)


def test_payload_gravity_is_the_com_jacobian(rng):
    """A payload's gravity torque is m g times the vertical row of its centre of mass's Jacobian.

    The reference is the LOCAL_WORLD_ALIGNED Jacobian of tool0 moved to the payload's centre of mass
    (pinocchio.getFrameJacobian and the point's offset), not the model the payload was added to.
    """
    ur5 = nldob.load_robot("ur5")
    mass, com = 2.0, np.array([0.01, -0.02, 0.06])
    loaded = ur5.with_payload("tool0", mass, com, np.diag([4e-3, 5e-3, 3e-3]))
    model, data = ur5.model, ur5.model.createData()
    frame = model.getFrameId("tool0")
    for _ in range(5):
        q = ur5.random_configuration(rng)
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        offset = data.oMf[frame].rotation @ com
        J_point = J[:3] - pin.skew(offset) @ J[3:]
        np.testing.assert_allclose(loaded.gravity(q) - ur5.gravity(q), mass * GRAVITY * J_point[2], atol=1e-10)


def test_with_payload_keeps_the_rest():
    """The added mass shows in D; friction, name, kinematics and the original robot are kept."""
    slider = nldob.load_robot("slider")
    heavier = slider.with_payload("handle", 0.5, [0.0, 0.0, 0.0])
    assert heavier.inertia(slider.neutral())[0, 0] == pytest.approx(0.416 + 0.5)
    assert slider.inertia(slider.neutral())[0, 0] == pytest.approx(0.416)
    np.testing.assert_array_equal(heavier.viscous, slider.viscous)
    np.testing.assert_array_equal(heavier.coulomb, slider.coulomb)
    assert heavier.name == slider.name and type(heavier) is type(slider)
    assert heavier.source == slider.source and heavier.dof_names == slider.dof_names


def test_payload_errors():
    """Unknown frames list the links; base frames, bad masses and unphysical inertias are refused."""
    ur5 = nldob.load_robot("ur5")
    with pytest.raises(UnknownRobotError, match=r"no frame 'gripper'.*tool0"):
        ur5.with_payload("gripper", 1.0, [0, 0, 0])
    with pytest.raises(InvalidParameterError, match="fixed to the base"):
        ur5.with_payload("base_link", 1.0, [0, 0, 0])
    with pytest.raises(InvalidParameterError, match="payload mass"):
        ur5.with_payload("tool0", 0.0, [0, 0, 0])
    with pytest.raises(InvalidParameterError, match="triangle inequality"):
        make_payload("tool0", 1.0, [0, 0, 0], np.diag([0.1, 0.1, 0.3]))
    with pytest.raises(InvalidParameterError, match="symmetric"):
        make_payload("tool0", 1.0, [0, 0, 0], [[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]])
