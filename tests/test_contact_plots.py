"""Tests of nldob.contact.plots: the events figure's panels carry each coordinate's own effort unit."""

from __future__ import annotations

import nldob
from nldob.contact.plots import panel_labels

_URDF = """<?xml version="1.0"?>
<robot name="planar_then_prismatic">
  <link name="base"/>
  <link name="carriage">
    <inertial><mass value="2.0"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="slide">
    <inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="floor" type="planar">
    <parent link="base"/><child link="carriage"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="lift" type="prismatic">
    <parent link="carriage"/><child link="slide"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/>
  </joint>
</robot>
"""


def test_panel_units_follow_the_joint_kinds(tmp_path):
    """A planar joint is two forces and a torque, a prismatic joint a force: the labels say N, N, N m, N.

    The panels once sniffed joint names and labelled the planar joint's three coordinates N m.
    """
    path = tmp_path / "planar.urdf"
    path.write_text(_URDF)
    robot = nldob.load_robot(str(path))
    labels = panel_labels(robot)
    assert [label.split("\n")[1] for label in labels] == ["[N]", "[N]", "[N m]", "[N]"]
    assert [label.split("\n")[0] for label in labels] == list(robot.dof_names)
