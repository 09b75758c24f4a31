<?xml version="1.0"?>
<!--
  The 1-DOF haptic slider of Gupta & O'Malley, "Disturbance-observer-based
  force estimation for haptic feedback", J. Dyn. Sys., Meas., Control (2011),
  Sec. 3.2: a palm-grip handle on a ball slider, driven by cable and pulley.

  Identified parameters (paper, Sec. 3.2):
    mass m = 0.416 kg, viscous damping 1.272 N s/m, Coulomb friction 0.24 N.
  Workspace about 0.15 m (travel +/-0.075 m), continuous force 4 N (Sec. 3.1).

  The joint axis is horizontal (x), so gravity does not act along it.
  The inertia tensor of the handle is irrelevant to a prismatic joint; a small
  positive one keeps the link physically valid for every parser.
-->
<robot name="slider_1dof">
  <link name="base"/>
  <link name="handle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.416"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
  <joint name="slider" type="prismatic">
    <parent link="base"/>
    <child link="handle"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.075" upper="0.075" effort="4.0" velocity="2.0"/>
    <dynamics damping="1.272" friction="0.24"/>
  </joint>
</robot>
