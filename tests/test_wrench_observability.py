"""Which wrench directions the joints observe, and the force-only estimate (nldob.wrench).

The references are independent of the estimate: the applied force itself, and the Jacobian of the point's
position by central finite differences (tau = f . dp/dq), not Pinocchio's frame Jacobian.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _logs import robot

import nldob
from nldob.exceptions import InvalidParameterError, SingularityWarning
from nldob.wrench import FORCE_NOISE, TORQUE_NOISE, contact_wrench, contact_wrench_result, frame_jacobian

LINK = 0.3  # m, every link of the 3-joint arms


def _three_joint_arm(axes: tuple[str, str, str]) -> nldob.RobotModel:
    """A serial arm of three revolute joints about ``axes`` (e.g. "zzz": planar), 0.3 m links along x, a tool."""
    model = pin.Model()
    parent, frame = 0, 0
    for i, axis in enumerate(axes):
        joint = {"x": pin.JointModelRX(), "y": pin.JointModelRY(), "z": pin.JointModelRZ()}[axis]
        offset = pin.SE3(np.eye(3), np.array([LINK if i else 0.0, 0.0, 0.0]))
        parent = model.addJoint(parent, joint, offset, f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia.FromBox(1.0, LINK, 0.05, 0.05), pin.SE3.Identity())
        frame = model.addBodyFrame(f"link{i + 1}", parent, pin.SE3.Identity(), frame)
    tip = pin.SE3(np.eye(3), np.array([LINK, 0.0, 0.0]))
    model.addFrame(pin.Frame("tool", parent, frame, tip, pin.FrameType.OP_FRAME))
    return nldob.RobotModel(model, Path(f"arm_{axes}"), name=f"arm_{axes}")


def _torque_of_force(r: nldob.RobotModel, q: np.ndarray, frame: str, force: np.ndarray, h: float = 1e-6):
    """tau_j = f . dp/dq_j of the frame's origin, by central differences (an independent reference)."""
    data, fid = r.model.createData(), r.model.getFrameId(frame)

    def position(config):
        pin.framesForwardKinematics(r.model, data, config)
        return data.oMf[fid].translation.copy()

    tau = np.empty(r.nv)
    for j in range(r.nv):
        step = np.zeros(r.nv)
        step[j] = h
        plus, minus = position(pin.integrate(r.model, q, step)), position(pin.integrate(r.model, q, -step))
        tau[j] = force @ (plus - minus) / (2 * h)
    return tau


def test_force_only_recovers_a_planar_push_on_a_three_joint_planar_arm():
    """An 8 N push in the plane of a planar 3R arm is recovered exactly by the force-only estimate.

    J_v has rank 2 (no joint moves the tool out of the plane): fx, fy are observable, fz and the moments are
    not, and the estimate's fz and moments are zero. Central differences have error ~1e-9 relative: 1e-6 N.
    """
    arm = _three_joint_arm(("z", "z", "z"))
    q = np.array([0.3, 0.8, -0.5])
    force = 8.0 * np.array([np.cos(1.1), np.sin(1.1), 0.0])
    tau = _torque_of_force(arm, q, "tool", force)
    result = contact_wrench_result(arm, q, tau, "tool", mode="force")
    np.testing.assert_allclose(result.wrench, [*force, 0.0, 0.0, 0.0], atol=1e-6)
    assert result.observable is not None
    assert result.observable.tolist() == [True, True, False, False, False, False]


def test_force_only_recovers_a_push_the_minimum_norm_wrench_gets_wrong():
    """On a spatial 3R arm (axes z, y, y) a pure 8 N force at the tool: the force-only estimate is exact.

    The 6-D minimum-norm wrench spreads it over forces and moments (its force is more than 10 % off), and it
    says so: in the 6-D solve the force axes are not all observable, in the force-only one they are.
    """
    arm = _three_joint_arm(("z", "y", "y"))
    q = np.array([0.4, -0.6, 1.1])
    force = np.array([3.0, -5.0, 5.6])
    force *= 8.0 / np.linalg.norm(force)
    tau = _torque_of_force(arm, q, "tool", force)
    only = contact_wrench_result(arm, q, tau, "tool", mode="force")
    np.testing.assert_allclose(only.wrench[:3], force, atol=1e-6)
    assert only.observable is not None
    assert only.observable[:3].all() and not only.observable[3:].any()
    full = contact_wrench_result(arm, q, tau, "tool")
    assert np.linalg.norm(full.wrench[:3] - force) > 0.1 * 8.0  # the minimum-norm guess
    assert full.observable is not None
    assert not full.observable[:3].all()


def test_near_a_singularity_the_unobservable_direction_is_flagged():
    """A Panda with its elbow nearly straight loses a direction, and the axes along it are flagged.

    At the upright Panda with joint 4 at -0.01 rad (the elbow nearly straight) and joint 6 at 1.5 rad, the
    smallest singular value of the hand Jacobian (0.0038) is below TORQUE_NOISE / FORCE_NOISE = 0.02; the axes
    with more than 10 % of their square outside the left singular vectors of the larger singular values are
    flagged, and only they (recomputed here from the Jacobian's SVD); with the elbow bent all six are observable.
    """
    r = robot("panda")
    q = r.neutral()
    q[3], q[5] = -0.01, 1.5  # the elbow nearly straight
    J = frame_jacobian(r, q, "panda_hand_tcp")
    U, s, _ = np.linalg.svd(J, full_matrices=False)
    floor = TORQUE_NOISE / FORCE_NOISE
    assert s[-1] < floor  # the posture is near a singularity by the rule's measure
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        result = contact_wrench_result(r, q, np.zeros(r.nv), "panda_hand_tcp")
    expected = (U[:, s >= floor] ** 2).sum(axis=1) >= 0.9
    assert result.observable is not None
    assert result.observable.tolist() == expected.tolist() and not result.observable.all()
    away = r.neutral()
    away[3] = -1.5
    bent = contact_wrench_result(r, away, np.zeros(r.nv), "panda_hand_tcp").observable
    assert bent is not None and bent.all()


def test_observability_per_sample_and_its_settings():
    """Over samples the mask has one row each; a larger force noise makes more directions observable."""
    r = robot("panda")
    q = np.array([r.neutral(), r.neutral()])
    q[0, 3], q[0, 5], q[1, 3] = -0.01, 1.5, -1.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SingularityWarning)
        strict = contact_wrench_result(r, q, np.zeros((2, r.nv)), "panda_hand_tcp")
        lax = contact_wrench_result(r, q, np.zeros((2, r.nv)), "panda_hand_tcp", force_noise=1e6)
    assert strict.observable is not None and lax.observable is not None
    assert strict.observable.shape == (2, 6) and not strict.observable[0].all() and strict.observable[1].all()
    assert lax.observable.all()
    with pytest.raises(InvalidParameterError, match="mode 'torque' is not one of"):
        contact_wrench(r, r.neutral(), np.zeros(r.nv), "panda_hand_tcp", mode="torque")
    with pytest.raises(InvalidParameterError, match="force_noise must be a positive"):
        contact_wrench(r, r.neutral(), np.zeros(r.nv), "panda_hand_tcp", force_noise=0.0)
