r"""Robot variants: the robot of a URDF as it is mounted, without editing the file.

Three edits, made once, by :func:`nldob.robots.load_robot` (and
:func:`nldob.robots.lock_missing` for the joints a log lacks):

- **Removing a subtree** (``remove_subtrees``, ``--remove-subtree LINK``): a
  hand or tool that is not mounted. The link, every link below it and every
  joint leading to them are deleted from the URDF's XML tree *before* Pinocchio
  parses it, so their mass is gone from the parent body too. (Pinocchio offers
  no subtree removal: ``buildReducedModel`` locks joints but keeps the bodies
  they move, merged into their parents, which is the point of locking.) Only
  elements are deleted, so every number Pinocchio reads is one
  :func:`nldob.robots.check_urdf_text` checked.
- **Locking joints** (``lock_joints``, ``--lock-joint NAME=VALUE``, in the
  joint's unit, rad or m): ``pinocchio.buildReducedModel`` at the reference
  configuration that holds those values (the neutral one elsewhere). The
  locked joint's body stays, fixed to its parent at that position: its mass
  and inertia are merged into the parent body by the parallel-axis theorem.
- **Repairing inertias** (``repair_inertia``, ``--repair-inertia``): each moving
  body whose mass and rotational inertia no rigid body can have (negative mass,
  not positive semi-definite, or breaking the triangle inequality) is replaced
  by the nearest consistent one, :func:`nldob.inertial.nearest_consistent`: the
  pseudo-inertia :math:`J(\pi)` of the body, in its joint's frame, with its
  eigenvalues raised to the margin :math:`\varepsilon = 10^{-6}\lambda_{\max}(J)`:
  of the bodies with :math:`J \succeq \varepsilon I` (strictly consistent) the
  nearest in the Frobenius norm of :math:`J` (Wensing, Kim & Slotine 2018), and
  within :math:`2\varepsilon` of the nearest :math:`J \succeq 0`. Consistent
  bodies are untouched.

:class:`RobotVariant` records what was asked, so that a loaded robot can be
loaded again the same way (the batch's workers do) and a resume can key on it.
:func:`fix_joints` writes the locks into the URDF's tree (each locked joint
``fixed``, its origin moved by the joint's motion at the locked value), so that
a URDF written from a variant (:func:`nldob.robots.urdf_as_loaded`) loads as
that variant with no option.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from nldob.exceptions import InvalidParameterError, UnknownRobotError
from nldob.inertial import nearest_consistent, parameters


@dataclass(frozen=True)
class RobotVariant:
    """How a URDF's robot was changed on loading (see the module docstring).

    Attributes:
        lock_joints: ``(joint, value)`` pairs, in the joint's unit (rad or m), sorted by joint.
        remove_subtrees: Links removed with everything below them, in the order given.
        repair_inertia: Whether inconsistent bodies were projected onto consistent ones.
    """

    lock_joints: tuple[tuple[str, float], ...] = ()
    remove_subtrees: tuple[str, ...] = ()
    repair_inertia: bool = False

    @classmethod
    def of(
        cls,
        lock_joints: Mapping[str, float] | None = None,
        remove_subtrees: Iterable[str] = (),
        repair_inertia: bool = False,
    ) -> RobotVariant:
        """The variant of :func:`nldob.robots.load_robot`'s arguments, checked.

        Raises:
            InvalidParameterError: A lock value that is not a finite number, a link name that is not a
                non-empty string, or ``repair_inertia`` not a bool.
        """
        locks: dict[str, float] = {}
        for name, value in (lock_joints or {}).items():
            if not isinstance(name, str) or not name:
                raise InvalidParameterError(f"lock_joints keys must be joint names, got {name!r:.80}")
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
                raise InvalidParameterError(f"lock value of joint {name!r} must be a number, got {value!r:.80}")
            if not math.isfinite(float(value)):
                raise InvalidParameterError(f"lock value of joint {name!r} must be finite, got {value!r}")
            locks[name] = float(value)
        links = tuple(remove_subtrees)
        for link in links:
            if not isinstance(link, str) or not link:
                raise InvalidParameterError(f"remove_subtrees must be link names, got {link!r:.80}")
        if not isinstance(repair_inertia, bool | np.bool_):
            raise InvalidParameterError(f"repair_inertia must be True or False, got {repair_inertia!r}")
        return cls(tuple(sorted(locks.items())), links, bool(repair_inertia))

    def with_locks(self, locks: Mapping[str, float]) -> RobotVariant:
        """This variant with ``locks`` added (a joint already locked keeps its value)."""
        merged = dict(locks) | dict(self.lock_joints)
        return replace(self, lock_joints=tuple(sorted(merged.items())))

    def options(self) -> list[str]:
        """The command-line options that load this variant (``[]`` for the URDF as written)."""
        out = [f"--remove-subtree {link}" for link in self.remove_subtrees]
        out += [f"--lock-joint {name}={value!r}" for name, value in self.lock_joints]
        return out + (["--repair-inertia"] if self.repair_inertia else [])


@dataclass(frozen=True)
class Repair:
    """One body changed by the inertia repair: its link and what it was and became.

    Attributes:
        link: The moving body's link (the first of those fixed together).
        before: Mass [kg], centre of mass (3,) [m] and principal moments about it (3,) [kg m^2].
        after: The same, repaired.
    """

    link: str
    before: tuple[float, tuple[float, ...], tuple[float, ...]]
    after: tuple[float, tuple[float, ...], tuple[float, ...]]

    def line(self) -> str:
        """One row of the repair table."""
        return f"{self.link}: " + " -> ".join(_body(*body) for body in (self.before, self.after))


def remove_subtrees(root: ElementTree.Element, links: Iterable[str], where: str) -> list[str]:
    """Delete each link of ``links`` with every link below it and the joints leading to them, in place.

    Returns:
        The names of the joints removed, in the URDF's order.

    Raises:
        UnknownRobotError: A link the URDF does not have.
        InvalidParameterError: The root link (nothing would be left).
    """
    names = [link.get("name") for link in root.findall("link")]
    children: dict[str, list[str]] = {}
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            children.setdefault(str(parent.get("link")), []).append(str(child.get("link")))
            parent_of[str(child.get("link"))] = str(parent.get("link"))
    removed: set[str] = set()
    for link in links:
        if link not in names:
            raise UnknownRobotError(f"{where} has no link {link!r} to remove; it has {_short(names)}")
        if link not in parent_of:
            raise InvalidParameterError(f"{where}: {link!r} is the root link; removing it would leave no robot")
        stack = [link]
        while stack:
            name = stack.pop()
            if name not in removed:
                removed.add(name)
                stack.extend(children.get(name, []))
    joints = []
    for element in list(root):
        child = element.find("child") if element.tag == "joint" else None
        if element.tag == "link" and element.get("name") in removed:
            root.remove(element)
        elif child is not None and child.get("link") in removed:
            joints.append(str(element.get("name")))
            root.remove(element)
    for transmission in root.findall("transmission"):  # urdfdom ignores them; ROS tools would miss the joint
        if any(element.get("name") in joints for element in transmission.findall("joint")):
            root.remove(transmission)
    return joints


#: Elements of a ``<joint>`` that only a moving joint has, dropped when it is fixed.
_MOVING_ONLY = ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller")


def fix_joints(root: ElementTree.Element, locks: Mapping[str, float], where: str) -> None:
    r"""Make each joint of ``locks`` a fixed joint at its value in the URDF tree ``root``, in place.

    A revolute joint locked at :math:`q` about its unit axis :math:`a` becomes a fixed
    joint with origin :math:`{}^pT_j\,\mathrm{Rot}(a, q)`, a prismatic one
    :math:`{}^pT_j\,\mathrm{Trans}(q a)`; its axis, limits, dynamics and mimic are dropped,
    and so are the ``<transmission>`` elements driving it. Loading the tree then gives the
    model :func:`lock` gives: urdfdom lumps the fixed child link into its parent body as
    ``buildReducedModel`` does.

    Raises:
        UnknownRobotError: A joint the tree does not have.
        InvalidParameterError: A joint that is neither revolute nor prismatic.
    """
    joints = {str(joint.get("name")): joint for joint in root.findall("joint")}
    for name, value in locks.items():
        joint = joints.get(name)
        if joint is None:
            raise UnknownRobotError(f"{where} has no joint {name!r} to fix; it has {_short(list(joints))}")
        kind = joint.get("type")
        if kind not in ("revolute", "prismatic"):
            raise InvalidParameterError(f"{where}: joint {name!r} is {kind!r}; only revolute and prismatic joints lock")
        axis_element = joint.find("axis")
        words = (axis_element.get("xyz") if axis_element is not None else None) or "1 0 0"
        axis = np.array([float(word) for word in words.split()], dtype=np.float64)
        axis /= np.linalg.norm(axis)
        if kind == "revolute":
            motion = pin.SE3(pin.exp3(axis * value), np.zeros(3))
        else:
            motion = pin.SE3(np.eye(3), axis * value)
        origin_element = joint.find("origin")
        if origin_element is None:
            origin_element = ElementTree.SubElement(joint, "origin")
        xyz = [float(word) for word in (origin_element.get("xyz") or "0 0 0").split()]
        rpy = [float(word) for word in (origin_element.get("rpy") or "0 0 0").split()]
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)) * motion
        origin_element.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
        origin_element.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placement.rotation)))
        joint.set("type", "fixed")
        for tag in _MOVING_ONLY:
            for element in joint.findall(tag):
                joint.remove(element)
    for transmission in root.findall("transmission"):
        if any(element.get("name") in locks for element in transmission.findall("joint")):
            root.remove(transmission)


def lock(model: pin.Model, locks: Mapping[str, float], where: str) -> pin.Model:
    """``model`` with each joint of ``locks`` fixed at its value (``pinocchio.buildReducedModel``).

    Raises:
        UnknownRobotError: A joint the model does not have.
        InvalidParameterError: A joint with more than one coordinate, a value outside the joint's
            limits, or every joint locked.
    """
    reference = np.array(pin.neutral(model), dtype=np.float64)
    ids = []
    for name, value in locks.items():
        if not model.existJointName(name):
            raise UnknownRobotError(f"{where} has no joint {name!r} to lock; it has {_short(list(model.names)[1:])}")
        index = model.getJointId(name)
        joint = model.joints[index]
        if joint.nq != 1:
            raise InvalidParameterError(
                f"{where}: joint {name!r} has {joint.nq} coordinates; only one-coordinate joints can be locked"
            )
        lower, upper = float(model.lowerPositionLimit[joint.idx_q]), float(model.upperPositionLimit[joint.idx_q])
        if not lower <= value <= upper:
            raise InvalidParameterError(
                f"{where}: joint {name!r} locked at {value!r}, outside its limits [{lower:.6g}, {upper:.6g}]"
            )
        reference[joint.idx_q] = value
        ids.append(index)
    if not ids:
        return model
    if len(ids) == model.njoints - 1:
        raise InvalidParameterError(f"{where}: every joint is locked; nothing is left to observe")
    reduced: pin.Model = pin.buildReducedModel(model, sorted(ids), reference)
    reduced.name = model.name
    return reduced


def repair_bodies(model: pin.Model, bad: Iterable[int], links: Mapping[int, str]) -> list[Repair]:
    """Replace the inertia of each joint index of ``bad`` by the nearest consistent one, in place.

    Args:
        model: The model whose ``inertias`` are changed.
        bad: Indices of the joints whose bodies are inconsistent.
        links: The link name of each joint's body, for the table.

    Returns:
        What changed, body by body.
    """
    repairs = []
    for index in bad:
        before = model.inertias[index]
        repaired = pin.Inertia.FromDynamicParameters(nearest_consistent(parameters(before)))
        model.inertias[index] = repaired
        repairs.append(Repair(links[index], _summary(before), _summary(repaired)))
    return repairs


def _summary(body: pin.Inertia) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    moments = np.linalg.eigvalsh(np.asarray(body.inertia, dtype=np.float64))
    return float(body.mass), tuple(float(x) for x in body.lever), tuple(float(x) for x in moments)


def _body(mass: float, com: tuple[float, ...], moments: tuple[float, ...]) -> str:
    numbers = ", ".join(f"{x:.4g}" for x in com)
    principal = ", ".join(f"{x:.4g}" for x in moments)
    return f"m {mass:.4g} kg, com ({numbers}) m, principal moments ({principal}) kg m^2"


def _short(names: list[str] | list[str | None]) -> str:
    shown = ", ".join(str(name) for name in names[:12])
    return shown + (f", ... ({len(names)} in all)" if len(names) > 12 else "")
