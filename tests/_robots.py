"""The suite's robots, loaded once per session and shared by the fixtures and the helpers.

The robots cover the joint types the library must handle:

- ``slider``: the paper's device, one prismatic joint with viscous and Coulomb friction;
- ``ur5``: six revolute joints (bounded), no friction in its URDF;
- ``panda``: seven revolute joints carrying the hand, its fingers (a ``<mimic>`` pair) locked closed
  by :func:`nldob.load_robot`, with URDF damping (prismatic joints: the slider);
- ``double_pendulum_continuous``: continuous joints (nq = 4, nv = 2);
- ``solo12_floating``: a free-flyer base (nq = nv + 1) with twelve revolute joints.

Tests import this module by its bare name (``from _robots import ROBOTS, robot``): ``tests/`` is on
``sys.path`` through pytest's ``pythonpath`` setting in ``pyproject.toml``, so the import works under
every import mode and whether or not ``tests/`` is a package.
"""

from __future__ import annotations

import functools

import nldob

#: Test robots by key: (``load_robot`` source, floating base).
ROBOTS: dict[str, tuple[str, bool]] = {
    "slider": ("slider", False),
    "ur5": ("ur5", False),
    "panda": ("panda", False),
    "double_pendulum_continuous": ("double_pendulum_continuous", False),
    "solo12_floating": ("solo12", True),
}
#: The keys of the fixed-base robots.
FIXED_BASE: list[str] = [key for key, (_, floating) in ROBOTS.items() if not floating]


@functools.cache
def robot(source: str, floating_base: bool = False) -> nldob.RobotModel:
    """A robot loaded once per session and shared: do not change it in a test (load your own instead)."""
    return nldob.load_robot(source, floating_base=floating_base)
