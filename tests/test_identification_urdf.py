"""Tests of nldob.identification.urdf: the identified URDF reads back to the same model, in Pinocchio and MuJoCo."""

from __future__ import annotations

import dataclasses
import os
import shutil
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _identification import PAYLOAD_COM, PAYLOAD_INERTIA, PAYLOAD_MASS, nominal, perturbed_links

import nldob
import nldob.robots
from nldob.contact.geometry import CollisionGeometry, load_collision_model
from nldob.exceptions import NonFiniteError, RobotFileError
from nldob.identification.urdf import write_urdf
from nldob.payload import make_payload


def _same_dynamics(a: nldob.RobotModel, b: nldob.RobotModel, rng: np.random.Generator) -> None:
    """D(q), C(q, v) v + G(q) and friction agree at random states (to rounding)."""
    for _ in range(5):
        q, v = a.random_configuration(rng), rng.normal(size=a.nv)
        np.testing.assert_allclose(a.inertia(q), b.inertia(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.nonlinear_effects(q, v), b.nonlinear_effects(q, v), rtol=0, atol=1e-11)
    np.testing.assert_array_equal(a.viscous, b.viscous)
    np.testing.assert_array_equal(a.coulomb, b.coulomb)


def _inertial(link: ET.Element) -> list[tuple[str, dict[str, str]]]:
    """A link's <inertial> children as (tag, attributes)."""
    inertial = link.find("inertial")
    return [] if inertial is None else [(child.tag, dict(child.attrib)) for child in inertial]


def test_rewritten_links_and_payload_read_back(tmp_path, rng):
    """Perturbed links, friction and a payload link: load_robot of the file is the same robot, bit for bit."""
    links = perturbed_links()
    links.set_friction(viscous=[0.8, 0.8, 0.6, 0.3, 0.3, 0.2], coulomb=[1.5, 1.5, 1.0, 0.5, 0.4, 0.3])
    payload = make_payload("tool0", PAYLOAD_MASS, PAYLOAD_COM, PAYLOAD_INERTIA)
    path = write_urdf(tmp_path / "true.urdf", links, payload, comment="test")
    back = nldob.load_robot(path)
    _same_dynamics(back, links.with_payload("tool0", PAYLOAD_MASS, PAYLOAD_COM, PAYLOAD_INERTIA), rng)
    root = ET.parse(path).getroot()
    fixed = [j for j in root.findall("joint") if j.get("name") == "payload_joint"]
    assert fixed and fixed[0].find("parent").get("link") == "tool0"  # type: ignore[union-attr]
    assert [link.find("inertial") for link in root.findall("link") if link.get("name") == "ee_link"] == [None]
    assert root.find("transmission") is not None  # the rest of the file is kept


def test_kept_links_are_the_sources(tmp_path, rng):
    """rewrite_links=None keeps the URDF's own inertials; False refuses links that are not the source's."""
    ur5 = nominal()
    payload = make_payload("tool0", 1.0, [0.0, 0.0, 0.05])
    path = write_urdf(tmp_path / "kept.urdf", ur5, payload, rewrite_links=None)
    source_links = {link.get("name"): _inertial(link) for link in ET.parse(ur5.source).getroot().findall("link")}
    written = {link.get("name"): _inertial(link) for link in ET.parse(path).getroot().findall("link")}
    assert {name: written[name] for name in source_links} == source_links
    _same_dynamics(nldob.load_robot(path), ur5.with_payload("tool0", 1.0, [0.0, 0.0, 0.05]), rng)
    with pytest.raises(RobotFileError, match="are not those of"):
        write_urdf(tmp_path / "x.urdf", perturbed_links(), payload, rewrite_links=False)
    assert not (tmp_path / "x.urdf").exists()


def test_mujoco_reads_the_written_urdf(tmp_path, rng):
    """MuJoCo (an independent parser and engine) compiles the file to the same inertia matrix and bias."""
    pytest.importorskip("mujoco", reason="the MuJoCo check needs the optional 'validate' extra")
    from nldob.apps.validation.mujoco_robot import MujocoRobot

    payload = make_payload("tool0", PAYLOAD_MASS, PAYLOAD_COM, PAYLOAD_INERTIA)
    robot = nldob.load_robot(write_urdf(tmp_path / "true.urdf", perturbed_links(), payload))
    sim = MujocoRobot(robot)
    for _ in range(3):
        q, v = robot.random_configuration(rng), rng.normal(size=6)
        np.testing.assert_allclose(sim.inertia(q), robot.inertia(q), atol=1e-9)
        np.testing.assert_allclose(sim.nonlinear_effects(q, v), robot.nonlinear_effects(q, v), atol=1e-8)


def test_bad_source(tmp_path):
    """A source that is not a URDF, or not this robot's, is refused with the file named."""
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(RobotFileError, match="cannot read URDF"):
        write_urdf(tmp_path / "out.urdf", nominal(), source=bad)
    with pytest.raises(RobotFileError, match="no joint 'shoulder_pan_joint'"):
        write_urdf(tmp_path / "out.urdf", nominal(), source=nldob.load_robot("slider").source)


@pytest.mark.parametrize("where", ["mass", "com", "payload"])
def test_a_non_finite_number_is_never_written(tmp_path, where):
    """A NaN or infinite mass or centre of mass (a fit gone wrong), or payload, is refused naming it; no file made.

    urdfdom would read ``value="nan"`` back as 0 (the first helper's load check refuses it), so a written
    NaN is a robot that loads wrong or not at all.
    """
    robot = nldob.load_robot("ur5")  # its own copy, changed below
    payload = None
    if where == "payload":
        payload = make_payload("tool0", PAYLOAD_MASS, PAYLOAD_COM, PAYLOAD_INERTIA)
        payload = dataclasses.replace(payload, mass=float("inf"))  # make_payload refuses it: made past the check
    else:
        body = robot.model.inertias[3]
        if where == "mass":
            body.mass = float("nan")
        else:
            body.lever = np.array([0.0, float("inf"), 0.0])
        robot.model.inertias[3] = body
    expected = "the payload's inertia" if where == "payload" else "the inertia of elbow_joint's body"
    with pytest.raises(NonFiniteError, match=rf"not writing .*out\.urdf: {expected}\["):
        write_urdf(tmp_path / "out.urdf", robot, payload)
    assert list(tmp_path.iterdir()) == []


def _frames(robot: nldob.RobotModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """Every frame's placement (4x4) at ``q``, by name."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {frame.name: data.oMf[k].homogeneous for k, frame in enumerate(robot.model.frames)}


@pytest.mark.parametrize(
    "variant",
    [
        {"lock_joints": {"panda_joint7": 0.3, "panda_finger_joint1": 0.03}},
        {"remove_subtrees": ["panda_hand"], "lock_joints": {"panda_joint2": -0.4}},
    ],
    ids=["locked", "hand-removed"],
)
def test_a_variant_is_written_as_the_robot_it_loads(tmp_path, rng, variant):
    """A variant written (links rewritten or kept) loads with no option as the same robot: joints, dynamics, frames.

    The locked joints are fixed in the file at their values, so every frame after them (the hand's and
    fingers' at the locked opening) is where the variant puts it, and urdfdom's lumping of the fixed
    links gives the bodies Pinocchio's reduced model merged (to rounding: 1e-12 on D, 1e-11 N m on h).
    """
    robot = nldob.load_robot("panda", **variant)
    robot.set_friction(viscous=0.4, coulomb=0.7)
    for rewrite in (True, None):
        back = nldob.load_robot(write_urdf(tmp_path / f"{rewrite}.urdf", robot, rewrite_links=rewrite))
        assert back.joint_names == robot.joint_names
        _same_dynamics(robot, back, rng)
        q = robot.random_configuration(rng)
        ours, theirs = _frames(robot, q), _frames(back, q)
        assert set(theirs) == set(ours)
        for name, placement in ours.items():
            np.testing.assert_allclose(theirs[name], placement, rtol=0, atol=1e-12, err_msg=name)
    assert "panda_hand" not in _frames(back, q) or "remove_subtrees" not in variant


def test_a_variant_not_recorded_is_refused(tmp_path):
    """A reduced model whose variant was not recorded is not written as if its locked joints moved."""
    robot = nldob.load_robot("panda", lock_joints={"panda_joint7": 0.3})
    stripped = nldob.RobotModel(robot.model, robot.source, robot.name)
    with pytest.raises(RobotFileError, match="moves joint 'panda_joint7'"):
        write_urdf(tmp_path / "out.urdf", stripped)


def _mesh_urdf(path: Path, filenames: list[str]) -> Path:
    """A two-joint URDF with one collision mesh per filename (on the second link) at ``path``."""
    collisions = "".join(f'<collision><geometry><mesh filename="{name}"/></geometry></collision>' for name in filenames)
    inertial = '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f'<robot name="m"><link name="base"/><link name="a">{inertial}</link><link name="b">{inertial}{collisions}'
        f'</link><joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>{limit}'
        f'</joint><joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>{limit}'
        "</joint></robot>"
    )
    return path


def _mesh_files(robot: nldob.RobotModel) -> list[str]:
    """The real path of every collision mesh Pinocchio loads for ``robot``."""
    return [os.path.realpath(obj.meshPath) for obj in load_collision_model(robot).geometryObjects]


def test_mesh_paths_resolve_from_the_written_urdf(tmp_path):
    """Relative paths are made relative to the new folder, package:// kept where it still resolves, else absolute.

    The same three meshes load from the written URDF as from the source; moving the written URDF's
    folder tree elsewhere would break the absolute one only where the source's own folder moved.
    """
    stl = Path(nldob.robots.robot_path("panda")[0]).parents[1] / "meshes" / "collision" / "link1.stl"
    workspace = tmp_path / "ws"
    (workspace / "pkg" / "meshes").mkdir(parents=True)
    shutil.copy(stl, workspace / "pkg" / "meshes" / "one.stl")
    shutil.copy(stl, workspace / "pkg" / "meshes" / "two.stl")
    names = ["../meshes/one.stl", "package://pkg/meshes/two.stl", "package://pkg/meshes/missing.stl"]
    source = _mesh_urdf(workspace / "pkg" / "urdf" / "m.urdf", names[:2])
    robot = nldob.load_robot(source)
    for target in (workspace / "out" / "near.urdf", tmp_path / "far" / "far.urdf"):
        target.parent.mkdir()
        back = nldob.load_robot(write_urdf(target, robot))
        assert _mesh_files(back) == _mesh_files(robot)
        written = [mesh.get("filename") for mesh in ET.parse(target).getroot().iter("mesh")]
        assert written[0] == os.path.relpath(workspace / "pkg" / "meshes" / "one.stl", target.parent)
        inside = target.parent.parent == workspace
        assert written[1] == (names[1] if inside else str(workspace / "pkg" / "meshes" / "two.stl"))
    unresolved = _mesh_urdf(workspace / "pkg" / "urdf" / "bad.urdf", names[2:])
    out = write_urdf(tmp_path / "bad.urdf", nldob.load_robot(unresolved))
    assert [mesh.get("filename") for mesh in ET.parse(out).getroot().iter("mesh")] == names[2:]


@pytest.mark.parametrize("variant", [{}, {"remove_subtrees": ["panda_hand"]}], ids=["as-loaded", "hand-removed"])
def test_the_written_panda_keeps_its_collision_geometry(tmp_path, variant):
    """example-robot-data's panda written elsewhere: its contact geometry loads, link for link, as the source's."""
    robot = nldob.load_robot("panda", **variant)
    (tmp_path / "elsewhere").mkdir()
    back = nldob.load_robot(write_urdf(tmp_path / "elsewhere" / "panda.urdf", robot))
    ours, theirs = CollisionGeometry(robot, spacing=0.05), CollisionGeometry(back, spacing=0.05)
    assert not theirs.notes
    assert Counter(s.link for s in theirs.surfaces) == Counter(s.link for s in ours.surfaces)
    assert len(theirs.surfaces) == (17 if not variant else 8)  # 17: 8 arm links, hand, 2 fingers x 4 capsules
    assert _mesh_files(back) == _mesh_files(robot)
