r"""The robot's collision surfaces: the URDF's ``<collision>`` elements as triangles and surface samples.

Pinocchio reads the ``<collision>`` elements into a ``pinocchio.GeometryModel``
(``pinocchio.buildGeomFromUrdf`` with ``GeometryType.COLLISION``; meshes are
loaded by coal, which ships with ``pin``). ``package://`` and relative mesh
paths are resolved against every directory above the URDF file, which is where
example-robot-data and a ROS workspace keep their packages
(:func:`nldob.robots.package_directories`); the URDF is read as the robot was
loaded, with its variant's subtrees removed and locked joints fixed. Each geometry is
turned into triangles in the frame of the joint that moves it (the
geometry's ``placement`` is relative to its parent joint):

- meshes (``coal.BVHModel``) as they are, with the outward normal of each
  triangle from its winding, flipped for the whole mesh if the signed volume
  :math:`\tfrac16\sum_t v_0\cdot(v_1\times v_2)` is negative (an inward-wound
  mesh);
- boxes, cylinders, spheres and capsules tessellated at the sample spacing.

Surface samples: each triangle is bisected at the midpoint of its longest
edge, and the halves again, until no edge is longer than the spacing
:math:`h`; the samples are the centroids of the pieces (so no point of the
surface is farther than :math:`h/\sqrt3` from a sample), with the triangle's
normal. A link without a ``<collision>`` element (or whose meshes cannot be
found) has no surface: contacts on it are localized on the line of action only.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from nldob import _checks
from nldob.exceptions import InvalidParameterError
from nldob.model import RobotModel
from nldob.robots import package_directories, urdf_as_loaded
from nldob.typing import Matrix

#: Default distance between surface samples (m).
SPACING = 0.02
#: Most surface samples of a robot's collision geometry (a robot arm has tens of thousands at 2 cm; 48 MB).
MAX_SURFACE_SAMPLES = 1_000_000


@dataclass(frozen=True)
class LinkSurface:
    """The collision surface of one URDF link, in the frame of the joint that moves it.

    Attributes:
        link: The URDF link (Pinocchio body frame) the geometry belongs to.
        joint: Index of the Pinocchio joint that moves the link (0: the fixed world).
        triangles: Triangle vertices (T, 3, 3), joint frame, metres.
        normals: Outward unit normal of each triangle (T, 3), joint frame.
        points: Surface samples (P, 3), joint frame.
        point_normals: Outward unit normal at each sample (P, 3).
        shape: ``"mesh"``, ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"capsule"``.
    """

    link: str
    joint: int
    triangles: np.ndarray = field(repr=False)
    normals: Matrix = field(repr=False)
    points: Matrix = field(repr=False)
    point_normals: Matrix = field(repr=False)
    shape: str = "mesh"


class CollisionGeometry:
    """Every collision surface of a robot, by joint.

    Args:
        robot: The robot; its URDF's ``<collision>`` elements are read.
        spacing: Distance between surface samples (m).

    Attributes:
        surfaces: Every link surface, in the order of the URDF's collision elements.
        notes: What could not be loaded, if anything.
    """

    surfaces: tuple[LinkSurface, ...]
    notes: tuple[str, ...]

    def __init__(self, robot: RobotModel, spacing: float = SPACING) -> None:
        """Load and sample the collision geometry; warn (and keep none) if the meshes cannot be loaded."""
        self.spacing = _checks.positive("spacing", spacing)
        self.robot = robot
        notes: list[str] = []
        surfaces: list[LinkSurface] = []
        try:
            geometry = load_collision_model(robot)
        except (ValueError, RuntimeError, OSError) as error:
            note = (
                f"collision geometry of {robot.name} not loaded ({error}); contacts are localized on the line of action"
            )
            warnings.warn(note, UserWarning, stacklevel=2)
            notes.append(note)
            geometry = None
        left = MAX_SURFACE_SAMPLES
        for obj in geometry.geometryObjects if geometry is not None else ():
            link = robot.model.frames[obj.parentFrame].name
            try:
                scale = np.asarray(obj.meshScale, dtype=np.float64)
                triangles, shape = _triangles(obj.geometry, scale, self.spacing, left)
                if triangles is None:
                    notes.append(f"{obj.name}: {type(obj.geometry).__name__} geometry is not supported, skipped")
                    continue
                surface = _surface(link, int(obj.parentJoint), obj.placement, triangles, shape, self.spacing, left)
            except InvalidParameterError as error:
                raise InvalidParameterError(
                    f"the collision geometry of {robot.name}'s link {link!r} ({obj.name}) {error} (at most "
                    f"{MAX_SURFACE_SAMPLES} for the robot): check its <collision> element, use a coarser spacing, "
                    "or localize on lines of action only (geometry=False; nldob events --no-geometry)"
                ) from error
            left -= len(surface.points)
            surfaces.append(surface)
        self.surfaces = tuple(surfaces)
        self.notes = tuple(notes)

    def on_joint(self, joint: int) -> list[LinkSurface]:
        """The surfaces moved by Pinocchio joint ``joint``."""
        return [surface for surface in self.surfaces if surface.joint == joint]

    def __repr__(self) -> str:
        """Number of surfaces and samples."""
        points = sum(len(s.points) for s in self.surfaces)
        return f"CollisionGeometry({self.robot.name!r}, {len(self.surfaces)} surfaces, {points} samples)"


def load_collision_model(robot: RobotModel) -> Any:
    """The ``pinocchio.GeometryModel`` of the URDF's ``<collision>`` elements (raises if a mesh is missing).

    Read from the URDF as the robot was loaded (:func:`nldob.robots.urdf_as_loaded`: removed subtrees
    gone, locked joints fixed), its mesh paths made absolute where they resolve from the source.
    """
    text = ElementTree.tostring(urdf_as_loaded(robot.source, robot.variant), encoding="unicode")
    return pin.buildGeomFromUrdfString(
        robot.model, text, pin.GeometryType.COLLISION, package_dirs=package_directories(robot.source)
    )


def _surface(
    link: str,
    joint: int,
    placement: pin.SE3,
    local: np.ndarray,
    shape: str,
    spacing: float,
    limit: int = MAX_SURFACE_SAMPLES,
) -> LinkSurface:
    """Move the triangles into the joint frame, orient them outward and sample them."""
    R, p = np.asarray(placement.rotation), np.asarray(placement.translation)
    triangles = np.einsum("ij,tkj->tki", R, local) + p
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    cross = np.cross(b - a, c - a)
    keep = np.linalg.norm(cross, axis=1) > 1e-14
    triangles, cross = triangles[keep], cross[keep]
    if np.einsum("ij,ij->", triangles[:, 0], np.cross(triangles[:, 1], triangles[:, 2])) < 0.0:
        triangles, cross = triangles[:, ::-1], -cross  # inward-wound mesh: reverse every triangle
    normals = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    points, point_normals = surface_samples(triangles, normals, spacing, limit)
    return LinkSurface(link, joint, triangles, normals, points, point_normals, shape)


def surface_samples(
    triangles: np.ndarray, normals: Matrix, spacing: float, limit: int = MAX_SURFACE_SAMPLES
) -> tuple[Matrix, Matrix]:
    """Centroids of the triangles bisected at their longest edge until every edge is at most ``spacing``.

    Raises:
        InvalidParameterError: More than ``limit`` samples (refused before they are made: the pieces double
            at each bisection).
    """
    pieces, owner = triangles, np.arange(len(triangles))
    done_points, done_owner = [], []
    done = 0
    while len(pieces):
        if done + len(pieces) > limit:
            raise InvalidParameterError(f"needs more than {limit} surface samples at a spacing of {spacing:g} m")
        lengths = np.stack(
            [np.linalg.norm(pieces[:, (i + 1) % 3] - pieces[:, (i + 2) % 3], axis=1) for i in range(3)], 1
        )
        longest = lengths.max(axis=1)
        small = longest <= spacing
        done_points.append(pieces[small].mean(axis=1))
        done_owner.append(owner[small])
        done += int(small.sum())
        big, owner = pieces[~small], owner[~small]
        opposite = lengths[~small].argmax(axis=1)  # the vertex facing the longest edge
        rows = np.arange(len(big))
        apex = big[rows, opposite]
        left, right = big[rows, (opposite + 1) % 3], big[rows, (opposite + 2) % 3]
        middle = 0.5 * (left + right)
        pieces = np.concatenate([np.stack([apex, left, middle], 1), np.stack([apex, middle, right], 1)])
        owner = np.concatenate([owner, owner])
    index = np.concatenate(done_owner)
    return np.concatenate(done_points), normals[index]


# ------------------------------------------------------------ tessellation
def _triangles(
    geometry: Any, scale: np.ndarray, spacing: float, limit: int = MAX_SURFACE_SAMPLES
) -> tuple[np.ndarray | None, str]:
    """Triangles (T, 3, 3) of a coal geometry in its own frame, and its kind (``None`` if unsupported).

    A round shape is tessellated at the spacing: more than ``limit`` triangles are refused before they are made.
    """
    kind = type(geometry).__name__
    if hasattr(geometry, "num_tris") and hasattr(geometry, "vertices"):
        vertices = np.asarray(geometry.vertices(), dtype=np.float64)
        faces = np.array([[geometry.tri_indices(i)[k] for k in range(3)] for i in range(geometry.num_tris)], dtype=int)
        if faces.size == 0:
            return None, "mesh"
        return vertices[faces], "mesh"
    if kind == "Box":
        return _box(np.asarray(geometry.halfSide, dtype=np.float64)), "box"
    if kind == "Sphere":
        return _revolved(float(geometry.radius), 0.0, spacing, limit), "sphere"
    if kind == "Capsule":
        return _revolved(float(geometry.radius), float(geometry.halfLength), spacing, limit), "capsule"
    if kind == "Cylinder":
        return _cylinder(float(geometry.radius), float(geometry.halfLength), spacing, limit), "cylinder"
    return None, kind


def _box(half: np.ndarray) -> np.ndarray:
    """The 12 triangles of a box centred at the origin, wound counter-clockwise seen from outside."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [corners[[a, b, c]] for a, b, c, d in quads] + [corners[[a, c, d]] for a, b, c, d in quads]
    return np.array(tris)


def _ring(radius: float, z: float, count: int) -> Matrix:
    angles = 2.0 * math.pi * np.arange(count) / count
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.full(count, z)])


def _strip(lower: Matrix, upper: Matrix) -> list[Matrix]:
    """Triangles between two rings of equal size (counter-clockwise seen from outside when lower is below)."""
    n = len(lower)
    out = []
    for i in range(n):
        j = (i + 1) % n
        out.append(np.array([lower[i], lower[j], upper[j]]))
        out.append(np.array([lower[i], upper[j], upper[i]]))
    return out


def _rings(count: int, levels: int, spacing: float, limit: int) -> None:
    """Refuse a tessellation of ``levels`` rings of ``count`` points (about 2 count levels triangles) over ``limit``."""
    if 2 * count * levels > limit:
        raise InvalidParameterError(f"needs more than {limit} triangles at a spacing of {spacing:g} m")


def _cylinder(radius: float, half_length: float, spacing: float, limit: int = MAX_SURFACE_SAMPLES) -> np.ndarray:
    """A cylinder along z: side strip and two fans."""
    count = max(12, math.ceil(2.0 * math.pi * radius / spacing))
    _rings(count, 2, spacing, limit)
    bottom, top = _ring(radius, -half_length, count), _ring(radius, half_length, count)
    tris = _strip(bottom, top)
    for i in range(count):
        j = (i + 1) % count
        tris.append(np.array([[0.0, 0.0, -half_length], bottom[j], bottom[i]]))
        tris.append(np.array([[0.0, 0.0, half_length], top[i], top[j]]))
    return np.array(tris)


def _revolved(radius: float, half_length: float, spacing: float, limit: int = MAX_SURFACE_SAMPLES) -> np.ndarray:
    """A sphere (``half_length`` 0) or a capsule along z: latitude rings on two hemispheres joined by a strip."""
    count = max(12, math.ceil(2.0 * math.pi * radius / spacing))
    levels = max(3, math.ceil(0.5 * math.pi * radius / spacing))
    _rings(count, 2 * levels, spacing, limit)
    south_latitudes = np.linspace(-0.5 * math.pi, 0.0, levels + 1)[1:]  # the poles are fan centres, not rings
    north_latitudes = np.linspace(0.0, 0.5 * math.pi, levels + 1)[:-1]
    rings = [_ring(radius * math.cos(phi), -half_length + radius * math.sin(phi), count) for phi in south_latitudes]
    rings += [_ring(radius * math.cos(phi), half_length + radius * math.sin(phi), count) for phi in north_latitudes]
    tris: list[Matrix] = []
    for lower, upper in itertools.pairwise(rings):
        tris += _strip(lower, upper)
    south, north = np.array([0.0, 0.0, -half_length - radius]), np.array([0.0, 0.0, half_length + radius])
    for i in range(count):
        j = (i + 1) % count
        tris.append(np.array([south, rings[0][j], rings[0][i]]))
        tris.append(np.array([north, rings[-1][i], rings[-1][j]]))
    return np.array(tris)
