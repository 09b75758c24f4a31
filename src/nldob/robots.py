"""Where robots come from: a URDF file, a built-in name or an example-robot-data name.

:func:`load_robot` turns any of them into a :class:`~nldob.model.RobotModel`
(only the kinematic tree and inertias are read; meshes are not loaded).

One parse: the URDF is read once, as text; that text is checked
(:func:`check_urdf_text`) and the same text is handed to Pinocchio
(``buildModelFromXML``), so the numbers checked are the numbers loaded. The
check refuses, in one line naming the link or joint: a DOCTYPE (its entities
would be expanded by one parser and dropped by the other), a number that is
not one finite float, or not as many as the attribute takes (``value="1 2"``,
which urdfdom drops, leaving the body massless), or a negative ``<dynamics>``
friction or damping (which Pinocchio would refuse naming no joint). What urdfdom
writes on standard error while parsing is caught: folded into the one-line
error when it fails, passed on when it succeeds.

Variants (:mod:`nldob.robot_variants`): a subtree removed from that XML tree
before Pinocchio parses it, joints locked on Pinocchio's reduced model,
inconsistent bodies repaired on request; :func:`lock_missing` locks the joints
a log lacks.

``<mimic>`` joints. Pinocchio can load a mimic joint (``mimic=True``), but its
forward dynamics (ABA), which the observers and the simulation use, refuse
one; loaded as an independent joint (as urdfdom does), it would be estimated
as if it were driven on its own. So a mimic joint is locked where the joint it
follows is locked (at ``multiplier * value + offset``), and a URDF file whose
mimic joint follows a free joint is refused, naming both and the way out. For a
built-in or example-robot-data name the joints that mimic joints follow are
locked at the neutral position by default, with a note: ``"panda"`` is the
7-joint arm carrying its hand, fingers closed (``--lock-joint
panda_finger_joint1=0.04`` opens them; ``--remove-subtree panda_hand`` drops
the hand).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from nldob import robot_variants
from nldob.exceptions import (
    InvalidParameterError,
    RobotFileError,
    RobotFileNotFoundError,
    UnknownRobotError,
)
from nldob.io.bag import DEFAULT_TOPIC
from nldob.io.chunked import open_chunks
from nldob.model import RobotModel
from nldob.robot_variants import RobotVariant

#: Robots shipped with nldob, by name, with the file under ``robots/``.
BUILTIN_ROBOTS: dict[str, str] = {"slider": "slider_1dof.urdf"}


def example_robot_names() -> list[str]:
    """Names of the example-robot-data robots that have a URDF (``[]`` if the package is absent)."""
    try:
        from example_robot_data import robots_loader  # optional: a missing package is not an error
    except ImportError:
        return []
    return sorted(name for name, loader in robots_loader.ROBOTS.items() if getattr(loader, "urdf_filename", ""))


def load_robot(
    source: str | os.PathLike[str],
    floating_base: bool = False,
    *,
    lock_joints: Mapping[str, float] | None = None,
    remove_subtrees: Iterable[str] = (),
    repair_inertia: bool = False,
) -> RobotModel:
    """Load a robot from a URDF file, a built-in name or an example-robot-data name, as it is mounted.

    Args:
        source: A path to a ``.urdf`` file; ``"slider"`` (the paper's 1-DOF
            haptic slider, ``robots/slider_1dof.urdf``); or an
            example-robot-data name such as ``"ur5"`` or ``"panda"`` (see
            :func:`example_robot_names`). Only the kinematic tree and inertias
            are read; meshes are not loaded.
        floating_base: Add a free-flyer root joint (``nq = nv + 1``); the
            observers then also estimate the external wrench on the base.
        lock_joints: Joints fixed at a value, in the joint's unit (rad or m):
            their bodies stay, merged into their parents (:mod:`nldob.robot_variants`).
        remove_subtrees: Links removed with every link below them (a hand or tool
            that is not mounted): their mass is gone.
        repair_inertia: Replace each body no rigid body can have by the nearest
            consistent one (a table of the changes in :attr:`RobotModel.notes`);
            ``False``: such a body is refused.

    Returns:
        The robot model; :attr:`RobotModel.variant` records the three options, and
        :attr:`RobotModel.notes` what was done.

    Raises:
        UnknownRobotError: ``source`` is neither an existing file nor a known name, or a joint
            or link to lock or remove that the robot does not have.
        RobotFileError: The file is missing, malformed, has no movable joint, an inconsistent
            body (without ``repair_inertia``), or a ``<mimic>`` joint that is not locked or removed.
        InvalidParameterError: A lock outside the joint's limits, or a bad option.
    """
    if not isinstance(source, str | os.PathLike):
        kind = type(source).__name__
        raise UnknownRobotError(f"robot source must be a URDF path or a robot name, got {kind} {source!r:.80}")
    if not isinstance(floating_base, bool | np.bool_):
        raise InvalidParameterError(f"floating_base must be True or False, got {floating_base!r}")
    variant = RobotVariant.of(lock_joints, remove_subtrees, repair_inertia)
    path, name = robot_path(source)
    text = read_urdf(path)
    root = check_urdf_text(text, path)  # before Pinocchio: urdfdom drops an unparsable number with a note on stderr
    notes: list[str] = []
    if variant.remove_subtrees:
        gone = robot_variants.remove_subtrees(root, variant.remove_subtrees, os.fspath(path))
        text = ElementTree.tostring(root, encoding="unicode")  # elements deleted: every number left was checked
        notes.append(f"removed {', '.join(variant.remove_subtrees)} and everything below (joints {', '.join(gone)})")
    model = _build(text, path, bool(floating_base))
    bad = check_bodies(model, path, refuse=not variant.repair_inertia)
    if bad:
        repairs = robot_variants.repair_bodies(model, bad, {joint: _link(model, joint) for joint in bad})
        notes.append("repaired inertias (nearest consistent body): " + "; ".join(r.line() for r in repairs))
    locks = _mimic_locks(root, dict(variant.lock_joints), model, path, builtin=name is not None, notes=notes)
    model = robot_variants.lock(model, locks, os.fspath(path))
    robot = RobotModel(model, path, name=name, floating_base=bool(floating_base))
    # the locks made, the mimic ones included: the file loaded with this variant is this robot (batch workers)
    robot.variant, robot.notes = variant.with_locks(locks), tuple(notes)
    return robot


def load_variant(source: str | os.PathLike[str], variant: RobotVariant, floating_base: bool = False) -> RobotModel:
    """:func:`load_robot` of ``source`` as ``variant`` (a robot's :attr:`~nldob.model.RobotModel.variant`)."""
    return load_robot(
        source,
        floating_base,
        lock_joints=dict(variant.lock_joints),
        remove_subtrees=variant.remove_subtrees,
        repair_inertia=variant.repair_inertia,
    )


def robot_path(source: str | os.PathLike[str]) -> tuple[Path, str | None]:
    """The URDF file of a robot source, and its name when it is a built-in or example-robot-data name.

    Raises:
        UnknownRobotError: Neither an existing file nor a known name.
        RobotFileNotFoundError: A ``.urdf`` path that does not exist.
    """
    text = os.fspath(source)
    if text in BUILTIN_ROBOTS:
        return _builtin_path(BUILTIN_ROBOTS[text]), text
    if text in example_robot_names():
        return _example_robot_path(text), text
    if text.lower().endswith(".urdf") or os.sep in text or Path(text).exists():
        path = Path(text)
        if not path.is_file():
            raise RobotFileNotFoundError(f"URDF file not found: {path}")
        return path, None
    known = ", ".join(sorted(BUILTIN_ROBOTS))
    examples = example_robot_names()
    extra = f"; example-robot-data: {', '.join(examples)}" if examples else " (install example-robot-data for more)"
    raise UnknownRobotError(f"unknown robot {text!r}: give a .urdf path, a built-in name ({known}){extra}")


def lock_missing(robot: RobotModel, log_joints: Sequence[str]) -> RobotModel:
    """``robot`` with the joints that ``log_joints`` lacks locked at the neutral position (``--lock-missing``).

    The robot itself when the log has every joint (or none of them: the log reader then says it is
    a log of another robot). The friction set on ``robot`` is kept for the joints left; a note in
    :attr:`RobotModel.notes` names the joints locked.

    Raises:
        InvalidParameterError: A missing joint that cannot be locked (more than one coordinate).
    """
    have = set(log_joints)
    missing = [name for name in robot.joint_names if name not in have]
    if not missing or len(missing) == len(robot.joint_names):
        return robot
    neutral = robot.neutral()
    model = robot.model
    locks = {name: float(neutral[model.joints[model.getJointId(name)].idx_q]) for name in missing}
    reduced = robot_variants.lock(model, locks, robot.name)
    out = RobotModel(reduced, robot.source, robot.name, robot.floating_base)
    kept = [k for k, name in enumerate(robot.dof_names) if name in out.dof_names]
    names = [robot.dof_names[k] for k in kept]
    out.set_friction(
        viscous=dict(zip(names, robot.viscous[kept].tolist(), strict=True)),
        coulomb=dict(zip(names, robot.coulomb[kept].tolist(), strict=True)),
    )
    shown = ", ".join(f"{name} = {value:g}" for name, value in locks.items())
    out.variant = robot.variant.with_locks(locks)
    out.notes = (*robot.notes, f"locked the joints the log lacks at the neutral position: {shown} (--lock-missing)")
    return out


def lock_missing_in(
    robot: RobotModel, logs: Iterable[str | os.PathLike[str]], topic: str = DEFAULT_TOPIC
) -> RobotModel:
    """:func:`lock_missing` for the joints that any of ``logs`` lacks (their headers read, not their rows).

    Raises:
        LogFileNotFoundError, LogFormatError: A log that cannot be opened.
    """
    have: set[str] | None = None
    for path in logs:
        names = set(open_chunks(path, None, robot.name, "ignore", topic).joint_names)
        have = names if have is None else have & names
    return robot if have is None else lock_missing(robot, sorted(have))


def urdf_as_loaded(
    source: str | os.PathLike[str], variant: RobotVariant, written_at: str | os.PathLike[str] | None = None
) -> ElementTree.Element:
    """The URDF tree of ``source`` as ``variant`` loads it, its mesh paths resolvable from ``written_at``.

    The tree (comments kept) with the variant's subtrees removed and its locked joints fixed at their
    values (:func:`nldob.robot_variants.fix_joints`), so that loading the tree with no option gives
    the robot :func:`load_variant` gives (inertias as the source's: a repair is not applied). Every
    ``<mesh>`` and ``<texture>`` filename that resolves from ``source`` (:func:`resolve_resource`)
    is rewritten to resolve to the same file from a URDF at ``written_at``: a ``package://`` path is kept
    when it resolves to that file from there, a relative path is made relative to ``written_at``'s
    folder; otherwise (and when ``written_at`` is ``None``) the path is made absolute. A filename that
    does not resolve from ``source`` is kept as written.

    Raises:
        RobotFileError: ``source`` unreadable or malformed (as :func:`load_robot`).
        UnknownRobotError: A link or joint of the variant that ``source`` does not have.
    """
    path = Path(source)
    text = read_urdf(path)
    check_urdf_text(text, path)
    root = ElementTree.fromstring(text, ElementTree.XMLParser(target=ElementTree.TreeBuilder(insert_comments=True)))
    robot_variants.remove_subtrees(root, variant.remove_subtrees, os.fspath(path))
    robot_variants.fix_joints(root, dict(variant.lock_joints), os.fspath(path))
    here = package_directories(path)
    there = package_directories(Path(written_at)) if written_at is not None else None
    for element in (*root.iter("mesh"), *root.iter("texture")):  # not a <plugin filename>: a library
        name = element.get("filename")
        found = resolve_resource(name, here) if name is not None else None
        if name is not None and found is not None:
            element.set("filename", _resolvable(name, found, written_at, there))
    return root


def package_directories(urdf: str | os.PathLike[str]) -> list[str]:
    """Every directory above the URDF file (symbolic links resolved): where mesh paths are looked up.

    ``package://PKG/PATH`` and relative paths are found, as Pinocchio finds them, in the first of
    these directories that holds them: the URDF's own folder first, then each folder above it, where
    example-robot-data and a ROS workspace keep their packages.
    """
    real = Path(os.path.realpath(urdf))
    return [str(parent) for parent in real.parents]


def resolve_resource(filename: str, directories: Sequence[str]) -> Path | None:
    """The file a URDF ``filename`` names, looked up as Pinocchio does; ``None`` if it is not found.

    ``package://PKG/PATH`` and relative paths in the first of ``directories`` that has them; an
    absolute path or ``file://`` URI as it is; any other URI scheme is not resolved (``None``).
    """
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    elif filename.startswith("package://"):
        filename = filename[len("package://") :]
        if os.path.isabs(filename):
            return None
    elif "://" in filename:
        return None
    if os.path.isabs(filename):
        return Path(filename) if os.path.isfile(filename) else None
    for directory in directories:
        candidate = os.path.join(directory, filename)
        if os.path.isfile(candidate):
            return Path(os.path.normpath(candidate))
    return None


def _resolvable(name: str, found: Path, written_at: str | os.PathLike[str] | None, there: list[str] | None) -> str:
    """``name`` (which resolves to ``found`` from the source) as a filename that resolves to it from ``written_at``."""
    if there is None or written_at is None:
        return str(found)
    if name.startswith("package://"):
        again = resolve_resource(name, there)
        if again is not None and os.path.samefile(again, found):
            return name
    elif "://" not in name and not os.path.isabs(name):
        try:
            relative = os.path.relpath(os.path.realpath(found), there[0])
        except ValueError:  # another drive (Windows)
            return str(found)
        again = resolve_resource(relative, there)
        if again is not None and os.path.samefile(again, found):
            return relative
        return str(found)
    return str(found) if not name.startswith("file://") else name


def _build(text: str, path: Path, floating_base: bool) -> pin.Model:
    """Pinocchio's model of the checked URDF ``text``; urdfdom's standard error folded into the one-line error."""
    root = pin.JointModelFreeFlyer() if floating_base else None
    with _stderr_caught() as said:
        try:
            model = pin.buildModelFromXML(text, root) if root is not None else pin.buildModelFromXML(text)
        except (ValueError, RuntimeError, OSError) as error:
            failed: Exception | None = error
        else:
            failed = None
    if failed is not None:
        first = next((line.strip() for line in said() if line.strip()), "")
        reason = " ".join(str(failed).split()) or type(failed).__name__
        raise RobotFileError(f"cannot read URDF {path}: {reason}" + (f" (urdfdom: {first})" if first else ""))
    if said():
        sys.stderr.write("".join(said()))
    return model


def _mimic_locks(
    root: ElementTree.Element,
    locks: dict[str, float],
    model: pin.Model,
    path: Path,
    builtin: bool,
    notes: list[str],
) -> dict[str, float]:
    """``locks`` with each ``<mimic>`` joint locked where the joint it follows is (see the module docstring).

    Raises:
        RobotFileError: A mimic joint whose leader is neither locked nor removed (a file;
            a built-in name has its leaders locked at the neutral position, with a note).
    """
    neutral = pin.neutral(model)
    locked_by_default = []
    for joint in root.findall("joint"):
        mimic = joint.find("mimic")
        name, leader = str(joint.get("name")), str(None if mimic is None else mimic.get("joint"))
        if mimic is None or (name in locks and leader in locks) or not model.existJointName(name):
            continue
        if leader not in locks and model.existJointName(leader) and builtin:
            locks[leader] = float(neutral[model.joints[model.getJointId(leader)].idx_q])
            locked_by_default.append(leader)
        if leader not in locks:
            raise RobotFileError(
                f"{path}: joint {name!r} mimics {leader!r}, which Pinocchio's forward dynamics cannot couple: "
                f"lock {leader!r} (--lock-joint {leader}=VALUE; {name!r} follows) or remove both (--remove-subtree)"
            )
        multiplier, offset = (float(mimic.get(key, default)) for key, default in (("multiplier", 1), ("offset", 0)))
        locks.setdefault(name, multiplier * locks[leader] + offset)
    if locked_by_default:
        notes.append(
            f"locked {', '.join(locked_by_default)} at the neutral position and the joints mimicking them "
            "(a <mimic> joint cannot be simulated; give --lock-joint to choose the position)"
        )
    return locks


#: Largest URDF read, in bytes (a robot's kinematics and inertias fit in far less).
MAX_URDF_BYTES = 64 << 20
#: The numbers of a link's ``<inertial>``: element, attributes, how many numbers each takes.
_INERTIAL = (
    ("mass", ("value",), 1),
    ("inertia", ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), 1),
    ("origin", ("xyz", "rpy"), 3),
)
#: The numbers of a ``<joint>`` the dynamics use, likewise.
_JOINT = (
    ("origin", ("xyz", "rpy"), 3),
    ("axis", ("xyz",), 3),
    ("limit", ("lower", "upper", "effort", "velocity"), 1),
    ("dynamics", ("damping", "friction"), 1),
    ("mimic", ("multiplier", "offset"), 1),
)


def read_urdf(path: str | os.PathLike[str]) -> str:
    """The text of a URDF file (UTF-8, at most :data:`MAX_URDF_BYTES`), read once.

    Raises:
        RobotFileError: Unreadable, too large, or not UTF-8.
    """
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_URDF_BYTES + 1)
    except OSError as error:
        raise RobotFileError(f"cannot read URDF {os.fspath(path)}: {error.strerror or error}") from error
    if len(data) > MAX_URDF_BYTES:
        raise RobotFileError(f"cannot read URDF {os.fspath(path)}: larger than {MAX_URDF_BYTES >> 20} MiB")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise RobotFileError(f"cannot read URDF {os.fspath(path)}: not UTF-8 (byte {error.start})") from error


def check_urdf_text(text: str, path: str | os.PathLike[str]) -> ElementTree.Element:
    """Refuse a URDF text Pinocchio would load differently from what it says (see the module docstring).

    Returns:
        The parsed XML tree (what :func:`load_robot` edits to remove a subtree).

    Raises:
        RobotFileError: A DOCTYPE or entity, malformed XML, the first bad number (not a finite
            float, or not as many as its attribute takes), or a negative ``<dynamics>`` friction
            or damping, naming the link or joint.
    """
    where = os.fspath(path)
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise RobotFileError(
            f"{where}: a URDF with a DOCTYPE or entities is refused (urdfdom does not expand them as "
            "Python's parser does); write the values out"
        )
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as error:
        raise RobotFileError(f"cannot read URDF {where}: {error}") from error
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is not None:
            _check_numbers(inertial, _INERTIAL, f"{where}: link {link.get('name')!r}: inertial")
    for joint in root.iter("joint"):
        name = f"{where}: joint {joint.get('name')!r}:"
        _check_numbers(joint, _JOINT, name)
        dynamics = joint.find("dynamics")
        for key in ("damping", "friction"):
            value = None if dynamics is None else dynamics.get(key)
            if value is not None and float(value) < 0.0:
                raise RobotFileError(f"{name} dynamics {key}={value!r:.80} is negative; a {key} coefficient is >= 0")
    return root


def _check_numbers(
    parent: ElementTree.Element, layout: tuple[tuple[str, tuple[str, ...], int], ...], what: str
) -> None:
    """Each attribute of ``layout`` under ``parent`` is exactly its count of finite floats."""
    for tag, keys, size in layout:
        element = parent.find(tag)
        for key in keys:
            value = None if element is None else element.get(key)
            if value is None:
                continue
            words = value.split()
            try:
                good = len(words) == size and all(math.isfinite(float(word)) for word in words)
            except ValueError:
                good = False
            if not good:
                expected = "a finite number" if size == 1 else f"{size} finite numbers"
                raise RobotFileError(f"{what} {tag} {key}={value!r:.80} is not {expected}")


@contextlib.contextmanager
def _stderr_caught() -> Iterator[Callable[[], list[str]]]:
    """Catch what C++ code writes on file descriptor 2 inside; yield a function giving its lines."""
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no standard error to catch
        yield lambda: lines
        return
    with tempfile.TemporaryFile() as spool:
        sys.stderr.flush()
        os.dup2(spool.fileno(), 2)
        try:
            yield lambda: lines
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            spool.seek(0)
            lines.extend(spool.read(1 << 16).decode("utf-8", "replace").splitlines(keepends=True))


def check_bodies(model: pin.Model, source: str | os.PathLike[str], refuse: bool = True) -> list[int]:
    r"""Refuse a moving body whose mass and inertia no rigid body can have, naming its link.

    For each body a joint moves (Pinocchio merges the links fixed to it, by
    the parallel-axis theorem), the mass :math:`m` must be finite and
    :math:`\ge 0` and the principal moments :math:`I_1 \le I_2 \le I_3` of its
    rotational inertia about the centre of mass must be :math:`\ge 0` and
    satisfy the triangle inequality :math:`I_1 + I_2 \ge I_3` (each moment is
    a sum of two of the three non-negative second moments of the mass, so
    every real body has them). A merged sum of physical links is physical,
    so checking the moving bodies is enough for the dynamics, which see
    nothing else. A massless, inertia-free body is accepted here (a frame
    holder); the joint-space inertia check of :class:`~nldob.model.RobotModel`
    refuses it if it leaves a joint without inertia.

    Args:
        model: The model.
        source: The URDF, for messages.
        refuse: Raise on the first offending body; ``False``: return them all (to repair).

    Returns:
        The indices of the joints whose bodies are inconsistent (``[]`` when ``refuse``).

    Raises:
        RobotFileError: With ``refuse``, the first offending body, by its link name, and the way
            out (``--repair-inertia``).
    """
    bad = []
    for joint in range(1, model.njoints):
        inertia = model.inertias[joint]
        mass = float(inertia.mass)
        moments = np.linalg.eigvalsh(np.asarray(inertia.inertia, dtype=np.float64))
        # relative: URDF moments are written with a few digits; absolute: merging zero inertias rounds to 1e-20
        tolerance = 1e-9 * float(np.abs(moments).max(initial=0.0)) + 1e-15
        problem = None
        if not math.isfinite(mass) or mass < 0.0:
            problem = f"mass {mass:.6g} kg is not a finite number >= 0"
        elif not np.isfinite(moments).all() or moments[0] < -tolerance:
            problem = f"rotational inertia is not positive semi-definite (principal moments {_moments(moments)})"
        elif moments[0] + moments[1] < moments[2] - tolerance:
            problem = (
                f"principal moments {_moments(moments)} violate the triangle inequality I1 + I2 >= I3 "
                f"({moments[0] + moments[1]:.6g} < {moments[2]:.6g}): no rigid body has them"
            )
        if problem is not None and refuse:
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint]
            merged = f" (with {', '.join(links[1:])} fixed to it)" if len(links) > 1 else ""
            raise RobotFileError(
                f"{os.fspath(source)}: link {_link(model, joint)!r}{merged}, moved by joint {model.names[joint]!r}: "
                f"{problem} (--repair-inertia, repair_inertia=True: use the nearest consistent body)"
            )
        if problem is not None:
            bad.append(joint)
    return bad


def _link(model: pin.Model, joint: int) -> str:
    """The first link a joint moves (its body's name), or the joint's name."""
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint]
    return str(links[0]) if links else str(model.names[joint])


def _moments(moments: np.ndarray) -> str:
    return ", ".join(f"{x:.6g}" for x in moments)


def _builtin_path(filename: str) -> Path:
    """Path of a built-in URDF, from the installed package (``nldob/urdf/``) or a source checkout (``robots/``).

    The installed folder is not ``nldob/robots/``: that name is this module's.
    """
    packaged = resources.files("nldob") / "urdf" / filename
    if packaged.is_file():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parents[2] / "robots" / filename
    if checkout.is_file():
        return checkout
    raise RobotFileError(f"built-in robot file {filename} is missing from the nldob installation")


def _example_robot_path(name: str) -> Path:
    from example_robot_data import robots_loader  # optional; only reached for a name it listed

    loader = robots_loader.ROBOTS[name]
    subpath: str = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return Path(str(robots_loader.getModelPath(subpath))) / subpath
