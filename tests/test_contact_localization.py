"""Localization: the point force on a link's collision surface that explains noise-free joint torques.

The torques are computed here by central finite differences of the contact point's forward kinematics,
tau_i = f . dp/dq_i (step 1e-6 rad, truncation error ~1e-12 relative), not with the Jacobians the localizer uses.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import nldob
from nldob.contact.geometry import CollisionGeometry
from nldob.contact.isolation import KinematicTree
from nldob.contact.localization import Localizer, _intersections

WEIGHTS = 2.0  # 1/T for a 0.5 N m threshold on every joint


@pytest.fixture(scope="module")
def setups() -> dict[str, tuple[nldob.RobotModel, CollisionGeometry, KinematicTree, Localizer]]:
    out = {}
    for name in ("ur5", "panda"):
        robot = nldob.load_robot(name)
        geometry = CollisionGeometry(robot)
        out[name] = (robot, geometry, KinematicTree(robot), Localizer(robot, geometry))
    return out


def _torque(robot: nldob.RobotModel, q: np.ndarray, joint: int, local: np.ndarray, force: np.ndarray) -> np.ndarray:
    """The torque J_p^T f by central differences of the world position of the joint-frame point ``local``."""
    model, data = robot.model, robot.model.createData()

    def world(config: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(model, data, config)
        return np.asarray(data.oMi[joint].act(local))

    tau = np.zeros(robot.nv)
    for i in range(robot.nv):
        step = np.zeros(robot.nv)
        step[i] = 1e-6
        tau[i] = force @ (world(pin.integrate(model, q, step)) - world(pin.integrate(model, q, -step))) / 2e-6
    return tau


def _first_entry(robot, geometry, q, link, rng):
    """A push from outside on ``link`` inside the friction cone, and where its line first enters the link's body.

    A line of random direction through a random point of the link's bounding box; its first entry into the
    body (every surface moved by the link's joint) must be on ``link``, with the direction within 40 degrees
    of the inward normal there (inside the localizer's 45-degree cone). Returns the joint, the entry point
    in the joint frame and in the world, the unit direction and the link whose surface the entry is on.
    """
    model, data = robot.model, robot.model.createData()
    joint = next(s.joint for s in geometry.surfaces if s.link == link)
    pin.forwardKinematics(model, data, q)
    placement = data.oMi[joint]
    rotation = np.asarray(placement.rotation)
    body = [
        (s, s.triangles @ rotation.T + placement.translation, s.normals @ rotation.T) for s in geometry.on_joint(joint)
    ]
    own = np.concatenate([tris.reshape(-1, 3) for s, tris, _ in body if s.link == link])
    low, high = own.min(axis=0), own.max(axis=0)
    for _ in range(1000):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        target = low + (high - low) * rng.random(3)
        entries = []
        for s, tris, outward in body:
            t, hit = _intersections(target - direction, direction, tris)
            entries += [(float(t[i]), s.link, outward[i]) for i in np.flatnonzero(hit & (outward @ direction < 0.0))]
        if not entries:
            continue
        first, owner, normal = min(entries, key=lambda entry: entry[0])
        if owner == link and -(normal @ direction) >= np.cos(np.radians(40.0)):
            world = target - direction + first * direction
            return joint, np.asarray(placement.actInv(world)), world, direction, owner
    raise AssertionError("no push inside the friction cone found")


def _conditioning(robot: nldob.RobotModel, q: np.ndarray, joint: int) -> float:
    """Smallest over largest singular value of the joint's 6 x nv Jacobian."""
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    s = np.linalg.svd(pin.getJointJacobian(robot.model, data, joint, pin.LOCAL_WORLD_ALIGNED), compute_uv=False)
    return float(s[-1] / s[0])


def _on_surface(geometry, link, robot, q, point) -> float:
    """Distance from ``point`` to the nearest surface sample of ``link`` (an upper bound on the distance to it)."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q)
    surfaces = [s for s in geometry.surfaces if s.link == link]
    placement = data.oMi[surfaces[0].joint]
    local = np.asarray(placement.actInv(point))
    return min(float(np.linalg.norm(s.points - local, axis=1).min()) for s in surfaces)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "link"), [("ur5", "wrist_3_link"), ("panda", "panda_link7"), ("panda", "panda_hand")])
def test_six_joint_links_give_the_first_entry_of_the_line_of_action(setups, name: str, link: str) -> None:
    """With six or more supporting joints the point is where the line of action first enters the link, within 1e-6 m.

    The truth is built as that entry (a push from outside along the force, inside the friction cone); the
    torques fix the line exactly, so only round-off and the finite-difference torques (~1e-9 relative)
    remain. Draws whose torque on the link's own joint is below two thresholds are skipped (the parent link
    then explains the torques within the noise allowance and is preferred: the isolation rule), and so are
    postures within 1 % of a singularity of the link's Jacobian.
    """
    robot, geometry, tree, localizer = setups[name]
    rng = np.random.default_rng(7)
    tested = 0
    while tested < 4:
        q = robot.random_configuration(rng)
        joint, local, world, direction, _ = _first_entry(robot, geometry, q, link, rng)
        force = 30.0 * direction
        tau = _torque(robot, q, joint, local, force)
        if abs(tau[robot.model.idx_vs[joint]]) * WEIGHTS < 2.0:
            continue  # the link's own joint hardly feels it: the parent explains it as well (tested elsewhere)
        if _conditioning(robot, q, joint) < 1e-2:
            continue  # near a singularity six joints fix only five wrench components
        tested += 1
        found = localizer.localize(q, tau, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(tau) > 0.05))
        assert found is not None and found.method == "surface"
        assert (found.joint, found.link) == (joint, link)
        assert np.linalg.norm(found.point - world) < 1e-6
        assert np.linalg.norm(found.force - force) < 1e-5 * 30.0
        assert found.residual < 1e-6


def test_five_joint_link_gives_a_point_on_the_surface_that_explains_the_torques(setups) -> None:
    """On the UR5's wrist_2_link (five joints: isolated solutions) the point lies on the surface and fits exactly.

    The polished point is on the mesh (within h/sqrt(3) of a sample, h the 2 cm spacing, and projected onto a
    triangle); its force reproduces the torques to 5e-3 of their size: the polish moves in the tangent plane
    of one facet, so where the solution lies across a facet edge it stops short of it.
    """
    robot, geometry, tree, localizer = setups["ur5"]
    rng = np.random.default_rng(3)
    tested = 0
    while tested < 4:
        q = robot.random_configuration(rng)
        joint, local, _world, direction, _ = _first_entry(robot, geometry, q, "wrist_2_link", rng)
        tau = _torque(robot, q, joint, local, 40.0 * direction)
        if abs(tau[4]) * WEIGHTS < 2.0:
            continue  # wrist_1_link would explain it as well (the isolation rule)
        tested += 1
        found = localizer.localize(q, tau, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(tau) > 0.05))
        assert found is not None and found.method == "surface" and found.link == "wrist_2_link"
        assert _on_surface(geometry, "wrist_2_link", robot, q, found.point) <= geometry.spacing / np.sqrt(3)
        assert found.residual < 5e-3


def test_too_few_joints_give_no_point_and_a_lower_bound_on_the_force(setups) -> None:
    """A push on the UR5's upper arm (two joints) fixes no point: none is reported, and |f| <= the true force.

    The force reported is the smallest among the surface samples that explain the torques as well, so it
    cannot exceed the true one (whose point is within a sample spacing of a sample that fits as well).
    """
    robot, geometry, tree, localizer = setups["ur5"]
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = robot.random_configuration(rng)
        joint, local, _world, direction, _ = _first_entry(robot, geometry, q, "upper_arm_link", rng)
        tau = _torque(robot, q, joint, local, 40.0 * direction)
        found = localizer.localize(q, tau, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(tau) > 0.05))
        assert found is not None and found.method == "none" and found.point is None
        assert found.link == "upper_arm_link"
        assert np.linalg.norm(found.force) <= 40.0 * 1.05


def test_without_geometry_the_point_is_on_the_line_of_action(setups) -> None:
    """With no collision surfaces, a wrist push gives the point of its line of action nearest the joint origin."""
    robot, geometry, tree, _ = setups["ur5"]
    localizer = Localizer(robot, None)
    rng = np.random.default_rng(5)
    q = robot.random_configuration(rng)
    joint, local, world, direction, _ = _first_entry(robot, geometry, q, "wrist_3_link", rng)
    tau = _torque(robot, q, joint, local, 25.0 * direction)
    found = localizer.localize(q, tau, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(tau) > 0.05))
    assert found is not None and found.method == "line"
    offset = found.point - world
    assert np.linalg.norm(offset - (offset @ direction) * direction) < 1e-6  # on the line through the true point
    assert np.linalg.norm(found.force - 25.0 * direction) < 1e-4


def _joint_of(robot: nldob.RobotModel, link: str) -> int:
    """The Pinocchio joint that moves ``link``."""
    return int(robot.model.frames[robot.model.getFrameId(link)].parentJoint)


def _flange_pushes(robot, geometry, rng, count: int):
    """Pushes on the Panda's hand and link 7 (alternately) whose torque on joint 7 is below two thresholds.

    These are the pushes the last joint hardly feels (a force nearly through its axis), where link 6 explains
    the torques as well: yields (q, joint, world point, force, torque).
    """
    found = 0
    while found < count:
        q = robot.random_configuration(rng)
        link = ("panda_hand", "panda_link7")[found % 2]
        joint, local, world, direction, _ = _first_entry(robot, geometry, q, link, rng)
        force = 30.0 * direction
        tau = _torque(robot, q, joint, local, force)
        if abs(tau[robot.model.idx_vs[joint]]) * WEIGHTS >= 2.0:
            continue
        found += 1
        yield q, joint, world, force, tau


@pytest.mark.slow
def test_a_push_the_last_joint_hardly_feels_lists_the_true_body_and_gives_no_open_point(setups) -> None:
    """Flange pushes through joint 7's axis (noise-free torques): never confidently on link 6.

    The true body (joint 7's: link 7 and the hand) is always among the candidates; a proximal link is reported
    only with more than one candidate; a point is given only where the candidates' points lie within
    POINT_SPREAD of each other, and then it is within POINT_SPREAD plus one sample spacing of the true point
    (the candidates include the true body, whose exact fit is the line's entry). Where the point is open the
    force is the best fit's: the true body explains the noise-free torques exactly, so its force is the true one
    (1e-4 relative: the polish and the finite-difference torques); where it is fixed the force is the proximal
    candidate's, a fit within one threshold of misfit, within 25 % (20 % at most over these draws).
    """
    from nldob.contact.localization import POINT_SPREAD

    robot, geometry, tree, localizer = setups["panda"]
    statuses = set()
    for q, joint, world, force, tau in _flange_pushes(robot, geometry, np.random.default_rng(0), 8):
        found = localizer.localize(q, tau, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(tau) * WEIGHTS > 3.0))
        assert found is not None
        joints = {_joint_of(robot, link) for link in found.candidates}
        assert joint in joints and found.candidates[0] == found.link
        assert found.joint == joint or len(found.candidates) > 1
        statuses.add(found.point_status)
        if found.point_status == "fixed":
            assert found.spread is not None and found.spread <= POINT_SPREAD
            assert np.linalg.norm(found.point - world) <= POINT_SPREAD + geometry.spacing
            assert np.linalg.norm(found.force - force) <= 0.25 * 30.0
        else:
            assert found.point_status == "open" and found.point is None and found.spread > POINT_SPREAD
            assert np.linalg.norm(found.force - force) <= 1e-4 * 30.0
    assert statuses == {"fixed", "open"}  # both cases drawn


@pytest.mark.slow
def test_noisy_flange_pushes_keep_the_true_body_among_the_candidates(setups) -> None:
    """With 0.1 N m torque noise (a fifth of the 0.5 N m threshold), flange pushes keep the true body listed.

    Over 12 pushes the true body is always a candidate, a given point is within POINT_SPREAD plus one sample
    spacing of the truth, and the median force error is below 10 % of the 30 N push (the noise moves the line
    of action; near-singular postures make single draws worse: 69 % at worst over 30 draws of seed 0).
    """
    from nldob.contact.localization import POINT_SPREAD

    robot, geometry, tree, localizer = setups["panda"]
    rng = np.random.default_rng(1)
    errors = []
    for q, joint, world, force, tau in _flange_pushes(robot, geometry, rng, 12):
        noisy = tau + rng.normal(0.0, 0.1, robot.nv)
        found = localizer.localize(q, noisy, np.full(robot.nv, WEIGHTS), tree.candidates(np.abs(noisy) * WEIGHTS > 3))
        assert found is not None and joint in {_joint_of(robot, link) for link in found.candidates}
        if found.point is not None:
            assert np.linalg.norm(found.point - world) <= POINT_SPREAD + geometry.spacing
        errors.append(np.linalg.norm(found.force - force) / 30.0)
    assert np.median(errors) < 0.1
