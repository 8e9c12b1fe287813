<?xml version="1.0"?>
<!-- A small three-joint arm for the MuJoCo engine's tests (hand-written; arm.xml beside it is the same arm as
     MJCF, with a gripper finger and position servos, as a MuJoCo Menagerie model would have them). -->
<robot name="arm">
  <link name="base"/>
  <joint name="arm_shoulder_pan" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="40" velocity="3"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="1.2"/>
      <inertia ixx="0.004" ixy="0.0001" ixz="0" iyy="0.005" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="arm_shoulder_lift" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="40" velocity="3"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="lower">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="arm_elbow" type="revolute">
    <parent link="lower"/><child link="fore"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="4"/>
    <dynamics damping="0.2"/>
  </joint>
  <link name="fore">
    <inertial>
      <origin xyz="0.12 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/>
    </inertial>
  </link>
</robot>
