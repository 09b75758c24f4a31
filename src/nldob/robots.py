"""Where robots come from: a URDF file, a built-in name or an example-robot-data name.

:func:`load_robot` turns any of them into a :class:`~nldob.model.RobotModel`
(only the kinematic tree and inertias are read; meshes are not loaded).

One parse: the URDF is read once, as text; that text is checked
(:func:`check_urdf_text`) and the same text is handed to Pinocchio
(``buildModelFromXML``), so the numbers checked are the numbers loaded. The
check refuses, in one line naming the link or joint: a DOCTYPE (its entities
would be expanded by one parser and dropped by the other), a number that is
not one finite float, or not as many as the attribute takes (``value="1 2"``,
which urdfdom drops, leaving the body massless). A ``<mimic>`` joint is
loaded as an independent joint (as urdfdom does) with a
:class:`~nldob.exceptions.RobotWarning` naming it, never silently. What urdfdom
writes on standard error while parsing is caught: folded into the one-line
error when it fails, passed on when it succeeds.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from nldob.exceptions import (
    InvalidParameterError,
    RobotFileError,
    RobotFileNotFoundError,
    RobotWarning,
    UnknownRobotError,
)
from nldob.model import RobotModel

#: Robots shipped with nldob, by name, with the file under ``robots/``.
BUILTIN_ROBOTS: dict[str, str] = {"slider": "slider_1dof.urdf"}


def example_robot_names() -> list[str]:
    """Names of the example-robot-data robots that have a URDF (``[]`` if the package is absent)."""
    try:
        from example_robot_data import robots_loader  # optional: a missing package is not an error
    except ImportError:
        return []
    return sorted(name for name, loader in robots_loader.ROBOTS.items() if getattr(loader, "urdf_filename", ""))


def load_robot(source: str | os.PathLike[str], floating_base: bool = False) -> RobotModel:
    """Load a robot from a URDF file, a built-in name or an example-robot-data name.

    Args:
        source: A path to a ``.urdf`` file; ``"slider"`` (the paper's 1-DOF
            haptic slider, ``robots/slider_1dof.urdf``); or an
            example-robot-data name such as ``"ur5"`` or ``"panda"`` (see
            :func:`example_robot_names`). Only the kinematic tree and inertias
            are read; meshes are not loaded.
        floating_base: Add a free-flyer root joint (``nq = nv + 1``); the
            observers then also estimate the external wrench on the base.

    Returns:
        The robot model.

    Raises:
        UnknownRobotError: ``source`` is neither an existing file nor a known name.
        RobotFileError: The file is missing, malformed or has no movable joint.
    """
    if not isinstance(source, str | os.PathLike):
        kind = type(source).__name__
        raise UnknownRobotError(f"robot source must be a URDF path or a robot name, got {kind} {source!r:.80}")
    if not isinstance(floating_base, bool | np.bool_):
        raise InvalidParameterError(f"floating_base must be True or False, got {floating_base!r}")
    text = os.fspath(source)
    name: str | None = None
    if text in BUILTIN_ROBOTS:
        path, name = _builtin_path(BUILTIN_ROBOTS[text]), text
    elif text in example_robot_names():
        path, name = _example_robot_path(text), text
    elif text.lower().endswith(".urdf") or os.sep in text or Path(text).exists():
        path = Path(text)
        if not path.is_file():
            raise RobotFileNotFoundError(f"URDF file not found: {path}")
    else:
        known = ", ".join(sorted(BUILTIN_ROBOTS))
        examples = example_robot_names()
        extra = f"; example-robot-data: {', '.join(examples)}" if examples else " (install example-robot-data for more)"
        raise UnknownRobotError(f"unknown robot {text!r}: give a .urdf path, a built-in name ({known}){extra}")
    text = read_urdf(path)
    check_urdf_text(text, path)  # before Pinocchio: urdfdom drops an unparsable number with a note on stderr
    root = pin.JointModelFreeFlyer() if bool(floating_base) else None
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
    check_bodies(model, path)
    return RobotModel(model, path, name=name, floating_base=bool(floating_base))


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


def check_urdf_text(text: str, path: str | os.PathLike[str]) -> None:
    """Refuse a URDF text Pinocchio would load differently from what it says (see the module docstring).

    Raises:
        RobotFileError: A DOCTYPE or entity, malformed XML, or the first bad number
            (not a finite float, or not as many as its attribute takes), naming the link or joint.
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
        if joint.find("mimic") is not None:
            warnings.warn(
                f"{name} its <mimic> is not honoured: the joint is loaded as an independent joint, "
                "estimated from its own column of the log",
                RobotWarning,
                stacklevel=3,
            )
        _check_numbers(joint, _JOINT, name)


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


def check_bodies(model: pin.Model, source: str | os.PathLike[str]) -> None:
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

    Raises:
        RobotFileError: The first offending body, by its link name.
    """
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
        if problem is not None:
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint]
            merged = f" (with {', '.join(links[1:])} fixed to it)" if len(links) > 1 else ""
            link = links[0] if links else model.names[joint]
            raise RobotFileError(
                f"{os.fspath(source)}: link {link!r}{merged}, moved by joint {model.names[joint]!r}: {problem}"
            )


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
