"""Shared fixtures: one session-scoped model per robot, and a parametrised ``robot``.

The robots cover the joint types the library must handle:

- ``slider``: the paper's device, one prismatic joint with viscous and Coulomb friction;
- ``ur5``: six revolute joints (bounded), no friction in its URDF;
- ``panda``: seven revolute joints plus two prismatic fingers, with URDF damping;
- ``double_pendulum_continuous``: continuous joints (nq = 4, nv = 2);
- ``solo12_floating``: a free-flyer base (nq = nv + 1) with twelve revolute joints.
"""

from __future__ import annotations

import numpy as np
import pytest

import nldob

ROBOTS = {
    "slider": ("slider", False),
    "ur5": ("ur5", False),
    "panda": ("panda", False),
    "double_pendulum_continuous": ("double_pendulum_continuous", False),
    "solo12_floating": ("solo12", True),
}
FIXED_BASE = [name for name, (_, floating) in ROBOTS.items() if not floating]


@pytest.fixture(scope="session")
def robots() -> dict[str, nldob.RobotModel]:
    """Every test robot, loaded once."""
    return {key: nldob.load_robot(source, floating_base=floating) for key, (source, floating) in ROBOTS.items()}


@pytest.fixture(params=list(ROBOTS))
def robot(request: pytest.FixtureRequest, robots: dict[str, nldob.RobotModel]) -> nldob.RobotModel:
    """Each test robot in turn."""
    return robots[request.param]


@pytest.fixture(params=FIXED_BASE)
def fixed_robot(request: pytest.FixtureRequest, robots: dict[str, nldob.RobotModel]) -> nldob.RobotModel:
    """Each fixed-base test robot in turn."""
    return robots[request.param]


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every run draws the same states."""
    return np.random.default_rng(20261213)
