"""Tests of nldob.units: the unit of each degree of freedom, of the external effort and of the observer gains."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
from _robots import robot

import nldob
from nldob.exceptions import InvalidParameterError
from nldob.units import dof_kinds, effort_units, gain_unit


def _urdf_kinds(name):
    """Linear or angular per joint of the URDF, from its <joint type> (read with ElementTree, not Pinocchio)."""
    r = robot(name)
    types = {joint.get("name"): joint.get("type") for joint in ET.parse(r.source).getroot().iter("joint")}
    return tuple("linear" if types[dof] == "prismatic" else "angular" for dof in r.dof_names)


@pytest.mark.parametrize("name", ["slider", "ur5", "panda", "double_pendulum_continuous"])
def test_kinds_follow_the_urdf_joint_types(name):
    """Prismatic joints are linear (effort in N), revolute and continuous ones angular (N m), as the URDF says."""
    assert dof_kinds(robot(name)) == _urdf_kinds(name)
    assert effort_units(robot(name)) == tuple("N" if k == "linear" else "N m" for k in _urdf_kinds(name))


def test_free_flyer_translation_is_linear():
    """A floating base's first three velocity coordinates translate (N), the next three turn (N m)."""
    kinds = dof_kinds(robot("solo12", floating_base=True))
    assert kinds[:6] == ("linear",) * 3 + ("angular",) * 3 and set(kinds[6:]) == {"angular"}


def test_gain_units():
    """The NDOB's c is in N m s/rad on revolute arms, N s/m on the slider, both on the Panda; K in 1/s."""
    assert gain_unit(robot("ur5"), "ndob") == "N m s/rad"
    assert gain_unit(robot("slider"), "ndob") == "N s/m"
    fingered = nldob.load_robot("panda", remove_subtrees=["panda_rightfinger"])  # the mimic finger gone: one is free
    assert gain_unit(fingered, "ndob") == "N m s/rad (N s/m on linear joints)"
    assert {gain_unit(robot(name), "momentum") for name in ("ur5", "slider", "panda")} == {"1/s"}
    with pytest.raises(InvalidParameterError, match="observer 'luenberger'"):
        gain_unit(robot("ur5"), "luenberger")
    with pytest.raises(TypeError, match="RobotModel"):
        dof_kinds("ur5")  # type: ignore[arg-type]
