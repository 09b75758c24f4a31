"""Collision surfaces: primitives tessellated with outward normals, meshes oriented, samples dense enough."""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import nldob
from nldob.contact.geometry import (
    MAX_SURFACE_SAMPLES,
    CollisionGeometry,
    _box,
    _cylinder,
    _revolved,
    surface_samples,
)
from nldob.exceptions import InvalidParameterError


def _area_volume_flux(triangles: np.ndarray) -> tuple[float, float, float]:
    """Area, signed volume (divergence theorem) and |sum of area-weighted normals| of a triangle soup."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    cross = np.cross(b - a, c - a)
    volume = float(np.einsum("ij,ij->", a, np.cross(b, c))) / 6.0
    return 0.5 * float(np.linalg.norm(cross, axis=1).sum()), volume, 0.5 * float(np.linalg.norm(cross.sum(axis=0)))


@pytest.mark.parametrize(
    ("triangles", "area", "volume", "tolerance"),
    [
        (_box(np.array([0.1, 0.2, 0.3])), 8 * (0.02 + 0.03 + 0.06), 8 * 0.006, 1e-12),
        (_cylinder(0.05, 0.1, 0.01), 2 * math.pi * 0.05 * (0.05 + 0.2), math.pi * 0.05**2 * 0.2, 0.02),
        (_revolved(0.05, 0.0, 0.01), 4 * math.pi * 0.05**2, 4 / 3 * math.pi * 0.05**3, 0.02),
        (_revolved(0.05, 0.1, 0.01), 4 * math.pi * 0.05**2 + 2 * math.pi * 0.05 * 0.2, 0.0020944, 0.02),
    ],
)
def test_primitives_are_closed_and_outward(triangles: np.ndarray, area: float, volume: float, tolerance: float) -> None:
    """Each primitive's area and volume match the analytic ones and its normals point out.

    Tessellation at 1 cm on a 5 cm radius undershoots by 1 - sin(x)/x ~ (2 pi r / n)^2 / 24 per ring: < 2 %.
    A closed surface has zero net area vector; a positive divergence-theorem volume means outward normals.
    """
    measured_area, measured_volume, flux = _area_volume_flux(triangles)
    assert measured_area == pytest.approx(area, rel=tolerance)
    assert measured_volume == pytest.approx(volume, rel=tolerance)
    assert flux < 1e-12 * max(1.0, measured_area)


def test_samples_cover_every_triangle_within_the_stated_distance() -> None:
    """Every point of a triangle is within h / sqrt(3) of a sample (h the spacing); normals are kept."""
    rng = np.random.default_rng(0)
    triangles = rng.uniform(-0.1, 0.1, size=(20, 3, 3))
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    h = 0.01
    points, point_normals = surface_samples(triangles, normals, h)
    for t in range(len(triangles)):
        uv = rng.random((200, 2))
        uv[uv.sum(axis=1) > 1] = 1 - uv[uv.sum(axis=1) > 1]
        probes = triangles[t, 0] + uv @ (triangles[t, 1:] - triangles[t, 0])
        mine = points[(point_normals == normals[t]).all(axis=1)]
        distance = np.linalg.norm(probes[:, None] - mine[None], axis=2).min(axis=1)
        assert distance.max() <= h / math.sqrt(3) + 1e-12


ARM_LINKS = {
    "ur5": {
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
        "ee_link",
    },
    "panda": {f"panda_link{i}" for i in range(8)} | {"panda_hand", "panda_leftfinger", "panda_rightfinger"},
}


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_example_robot_meshes_load_closed_and_outward(name: str) -> None:
    """The URDF's collision meshes load (package:// resolved) on their links, each closed with outward normals."""
    robot = nldob.load_robot(name)
    geometry = CollisionGeometry(robot)
    assert not geometry.notes
    assert ARM_LINKS[name] <= {s.link for s in geometry.surfaces}
    for surface in geometry.surfaces:
        area, volume, flux = _area_volume_flux(surface.triangles)
        assert volume > 0.0, surface.link
        assert flux < 1e-6 * area, surface.link
        assert np.allclose(np.linalg.norm(surface.point_normals, axis=1), 1.0)


def test_missing_mesh_warns_and_leaves_no_surface(tmp_path: Path) -> None:
    """A URDF whose collision mesh is missing loads with a warning naming the problem, and no surfaces."""
    urdf = (Path(__file__).parents[1] / "robots" / "slider_1dof.urdf").read_text()
    urdf = urdf.replace(
        "</inertial>",
        '</inertial>\n    <collision><geometry><mesh filename="package://nowhere/handle.stl"/></geometry></collision>',
    )
    path = tmp_path / "slider_mesh.urdf"
    path.write_text(urdf)
    robot = nldob.load_robot(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        geometry = CollisionGeometry(robot)
    assert geometry.surfaces == ()
    assert any("collision geometry" in str(w.message) for w in caught)


def _slider_with(tmp_path: Path, geometry: str) -> nldob.RobotModel:
    """The slider with one ``<collision>`` element of the given ``<geometry>`` content."""
    urdf = (Path(__file__).parents[1] / "robots" / "slider_1dof.urdf").read_text()
    urdf = urdf.replace("</inertial>", f"</inertial>\n    <collision><geometry>{geometry}</geometry></collision>")
    path = tmp_path / "slider_shape.urdf"
    path.write_text(urdf)
    return nldob.load_robot(path)


@pytest.mark.parametrize(
    "geometry",
    ['<box size="100 100 100"/>', '<sphere radius="50"/>', '<cylinder radius="50" length="100"/>'],
)
@pytest.mark.slow
def test_a_huge_collision_shape_is_refused_stating_the_bound(tmp_path: Path, geometry: str) -> None:
    """A 100 m shape sampled at 2 cm (10^9 samples, a MemoryError before) is refused in one line, at once.

    The line names the link, the bound and the ways out; the pieces are counted before each bisection doubles
    them, and a round shape's triangles before they are made, so nothing large is ever allocated.
    """
    robot = _slider_with(tmp_path, geometry)
    started = time.perf_counter()
    expected = r"link '.*' \(.*\) needs more than \d+ (surface samples|triangles)"
    with pytest.raises(InvalidParameterError, match=expected) as info:
        CollisionGeometry(robot)
    assert time.perf_counter() - started < 10.0
    message = str(info.value)
    assert "\n" not in message and f"at most {MAX_SURFACE_SAMPLES} for the robot" in message
    assert "--no-geometry" in message


def test_a_shape_within_the_bound_is_sampled(tmp_path: Path) -> None:
    """A 1 m box at 2 cm (within the bound) gives samples no farther than h / sqrt(3) from any of its corners."""
    geometry = CollisionGeometry(_slider_with(tmp_path, '<box size="1 1 1"/>'))
    (surface,) = geometry.surfaces
    assert 0 < len(surface.points) <= MAX_SURFACE_SAMPLES
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    offset = np.asarray(surface.triangles).reshape(-1, 3).mean(axis=0)  # the box's centre in the joint frame
    distances = np.linalg.norm(surface.points[None] - (corners + offset)[:, None], axis=2).min(axis=1)
    assert distances.max() <= geometry.spacing / np.sqrt(3.0) + 1e-12
