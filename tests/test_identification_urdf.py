"""Tests of nldob.identification.urdf: the identified URDF reads back to the same model, in Pinocchio and MuJoCo."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from _identification import PAYLOAD_COM, PAYLOAD_INERTIA, PAYLOAD_MASS, nominal, perturbed_links

import nldob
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
