<?xml version="1.0"?>
<!--
  ftsmc's tests: robots/two_link/two_link.urdf with motors' limits (400 and 250 N·m, 1.5 rad/s) in place
  of its 1e6 placeholders, so that a tune on the paper's arm has limits to keep.

  The two-link planar arm of the source paper, Section 5, (62)-(63), with its TRUE masses.
  Point masses at the link tips (zero rotational inertia): m1 = 0.5 kg at l1 = 1 m,
  m2 = 1.5 kg at l2 = 0.8 m. The arm moves in the x-z plane; q = 0 is horizontal and
  gravity acts along -z, so G(q) = [N5 cos q1 + N6 cos(q1+q2), N6 cos(q1+q2)].
  What URDF cannot hold (the reflected rotor inertias J1 = J2 = 5 kg m^2 as armature,
  g = 9.8 m/s^2, the nominal masses) is in two_link.toml beside this file.
-->
<robot name="two_link">
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>

  <link name="base">
    <visual>
      <geometry><box size="0.2 0.2 0.1"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1000" upper="1000" effort="400" velocity="1.5"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1000" upper="1000" effort="250" velocity="1.5"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.8"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
