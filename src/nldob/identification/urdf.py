"""Write a robot's URDF with its inertial parameters and joint friction replaced, and a payload link added.

The kinematics (links, joints, origins, axes, limits), visuals, collisions
and every other element of the source URDF are kept, as the robot was loaded
(:func:`nldob.robots.urdf_as_loaded`): the subtrees its variant removed are
gone and the joints it locked are fixed at their values, so that the file
loads as that robot with no option; every mesh path that resolved from the
source resolves to the same file from the written URDF (a ``package://`` path
kept where it still resolves, a relative path made relative to the new folder,
else an absolute path). What is written:

- ``<inertial>`` of each moving link, when the links are rewritten: the
  whole body of its joint (Pinocchio merges links fixed to a joint into one
  body), in the link's frame: ``<origin xyz>`` the centre of mass, ``rpy``
  zero, the inertia about the centre of mass in the link's axes. Links fixed
  to a moving link lose their ``<inertial>``, since it is in the lumped body;
- ``<dynamics damping friction>`` of each moving joint: the robot's viscous and
  Coulomb coefficients;
- a payload as a new link fixed to the link of its frame (``<joint
  type="fixed">`` with the frame's placement in that link).

Numbers are written with Python's shortest round-trip representation, so
reading the file back gives the same model to the last bit.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from nldob.exceptions import RobotFileError, UnknownRobotError
from nldob.io.writers import Inputs, atomic_path, check_finite_output
from nldob.model import RobotModel
from nldob.payload import Payload, frame_placement
from nldob.robots import urdf_as_loaded
from nldob.typing import Matrix, Vector


def write_urdf(
    path: str | os.PathLike[str],
    robot: RobotModel,
    payload: Payload | None = None,
    rewrite_links: bool | None = True,
    comment: str = "",
    source: str | os.PathLike[str] | None = None,
    inputs: Inputs = (),
) -> Path:
    """Write ``robot``'s URDF with its inertias and friction, and ``payload`` as an added link (atomically).

    Args:
        path: The URDF to write.
        robot: The robot whose inertial parameters and friction are written
            (without the payload: it is written as its own link).
        payload: A payload to add at its frame, or ``None``.
        rewrite_links: Replace the links' ``<inertial>``; ``False``: keep the source's, which
            must then be ``robot``'s; ``None``: only if they are not.
        comment: A comment placed at the top of the ``<robot>`` element.
        inputs: Files the URDF must never replace (the source URDF is always one).
        source: The URDF to start from (default ``robot.source``).

    Returns:
        The path written.

    Raises:
        NonFiniteError: A number to write is NaN or infinite (nothing is written).
        RobotFileError: The source URDF is unreadable or does not describe ``robot``, or
            ``rewrite_links=False`` with links that are not the source's.
    """
    _check_finite(path, robot, payload)
    origin = Path(source if source is not None else robot.source)
    try:
        root = urdf_as_loaded(origin, robot.variant, path)
    except UnknownRobotError as error:
        raise RobotFileError(f"{origin} is not {robot.name}'s URDF: {error}") from error
    if root.tag != "robot":
        raise RobotFileError(f"{origin} is not a URDF (no <robot> element)")
    if not rewrite_links:
        same = _same_links(ET.tostring(root, encoding="unicode"), robot.model)
        if rewrite_links is False and not same:
            raise RobotFileError(f"{robot.name}'s links are not those of {origin}: write them (rewrite_links=True)")
        rewrite_links = not same
    tree = ET.ElementTree(root)
    joints = {element.get("name"): element for element in root.findall("joint")}  # not <transmission>s
    links = {element.get("name"): element for element in root.findall("link")}
    model = robot.model
    for index in range(1, model.njoints):
        name = model.names[index]
        element = joints.get(name)
        if element is None or element.find("child") is None:
            raise RobotFileError(
                f"{robot.source} has no joint {name!r} with a child link: it is not {robot.name}'s URDF"
            )
        coordinate = model.joints[index].idx_v
        _set_dynamics(element, float(robot.viscous[coordinate]), float(robot.coulomb[coordinate]))
        if rewrite_links:
            child = str(element.find("child").get("link"))  # type: ignore[union-attr]
            _set_inertial(links[child], model.inertias[index])
            for frame in model.frames:
                if frame.type == pin.FrameType.BODY and frame.parentJoint == index and frame.name != child:
                    for inertial in links[frame.name].findall("inertial") if frame.name in links else []:
                        links[frame.name].remove(inertial)
    moving = [str(j.get("name")) for j in root.findall("joint") if j.get("type", "fixed") != "fixed"]
    extra = [name for name in moving if not robot.model.existJointName(name)]
    if extra:
        raise RobotFileError(
            f"{origin} moves joint {extra[0]!r}, which {robot.name} does not have: not its URDF "
            "(or a variant not recorded in RobotModel.variant)"
        )
    if payload is not None:
        _add_payload(root, links, model, payload)
    if comment:
        root.insert(0, ET.Comment(f" {comment} "))
    ET.indent(tree, space="  ")
    with atomic_path(path, (*inputs, source or robot.source)) as temporary:  # never over the URDF read
        tree.write(temporary, encoding="utf-8", xml_declaration=True)
    return Path(path)


def _check_finite(path: str | os.PathLike[str], robot: RobotModel, payload: Payload | None) -> None:
    """Every number written (friction, each body's and the payload's inertia) finite, or NonFiniteError naming it."""
    target = os.fspath(path)
    check_finite_output(target, "viscous", np.asarray(robot.viscous, dtype=np.float64))
    check_finite_output(target, "coulomb", np.asarray(robot.coulomb, dtype=np.float64))
    for index in range(1, robot.model.njoints):
        parameters = np.asarray(robot.model.inertias[index].toDynamicParameters(), dtype=np.float64)
        check_finite_output(target, f"the inertia of {robot.model.names[index]}'s body", parameters)
    if payload is not None:
        parameters = np.asarray(payload.spatial_inertia().toDynamicParameters(), dtype=np.float64)
        check_finite_output(target, "the payload's inertia", parameters)


def _same_links(text: str, model: pin.Model) -> bool:
    """Whether the URDF ``text`` gives ``model``'s body inertias (to 1e-12 relative)."""
    try:
        written = pin.buildModelFromXML(text)
    except (ValueError, RuntimeError, OSError) as error:
        raise RobotFileError(f"cannot read URDF: {error}") from error
    if written.njoints != model.njoints:
        return False
    for a, b in zip(list(written.inertias)[1:], list(model.inertias)[1:], strict=True):
        scale = max(1.0, float(np.abs(b.toDynamicParameters()).max()))
        if np.abs(a.toDynamicParameters() - b.toDynamicParameters()).max() > 1e-12 * scale:
            return False
    return True


def _number(value: float) -> str:
    return repr(float(value)) if value != 0.0 else "0"


def _vector(values: Vector | list[float]) -> str:
    return " ".join(_number(x) for x in values)


def _set_dynamics(joint: ET.Element, viscous: float, coulomb: float) -> None:
    dynamics = joint.find("dynamics")
    if dynamics is None:
        dynamics = ET.SubElement(joint, "dynamics")
    dynamics.set("damping", _number(viscous))
    dynamics.set("friction", _number(coulomb))


def _set_inertial(link: ET.Element, inertia: pin.Inertia) -> None:
    for old in link.findall("inertial"):
        link.remove(old)
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz=_vector(np.array(inertia.lever)), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_number(inertia.mass))
    moment: Matrix = np.array(inertia.inertia)
    ET.SubElement(
        inertial,
        "inertia",
        ixx=_number(moment[0, 0]),
        ixy=_number(moment[0, 1]),
        ixz=_number(moment[0, 2]),
        iyy=_number(moment[1, 1]),
        iyz=_number(moment[1, 2]),
        izz=_number(moment[2, 2]),
    )
    link.insert(0, inertial)


def _add_payload(root: ET.Element, links: dict[str | None, ET.Element], model: pin.Model, payload: Payload) -> None:
    """The payload as a link fixed to the link (body frame) its frame belongs to."""
    joint, placement = frame_placement(model, payload.frame)
    bodies = [f for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint and f.name in links]
    named = [f for f in bodies if f.name == payload.frame]
    if not (named or bodies):
        raise UnknownRobotError(f"frame {payload.frame!r} belongs to no link of the URDF")
    parent = (named or bodies)[0]
    relative = parent.placement.actInv(placement)
    name = "payload"
    while name in links:
        name = f"{name}_"
    link = ET.SubElement(root, "link", name=name)
    _set_inertial(link, payload.spatial_inertia())
    fixed = ET.SubElement(root, "joint", name=f"{name}_joint", type="fixed")
    ET.SubElement(fixed, "parent", link=parent.name)
    ET.SubElement(fixed, "child", link=name)
    rpy = pin.rpy.matrixToRpy(relative.rotation)
    ET.SubElement(fixed, "origin", xyz=_vector(np.array(relative.translation)), rpy=_vector(np.array(rpy)))
    links[name] = link
