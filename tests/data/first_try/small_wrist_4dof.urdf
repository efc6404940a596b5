<?xml version="1.0"?>
<!--
  small_wrist_4dof.urdf (test data, issue 7): a small RRR arm (base yaw, shoulder pitch,
  elbow pitch; links 0.12 m and 0.1 m, thin rods of 0.08 kg and 0.05 kg) with a wrist pitch
  joint (0.03 m, 0.02 kg) that the configs lock, leaving 3 DoF with lambda_min(M) of a few
  1e-4 kg m^2. Effort 3 N m, velocity 5 rad/s.
-->
<robot name="small_wrist_4dof">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="9.6e-05" iyz="0" izz="9.6e-05"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="6.25e-07" ixy="0" ixz="0" iyy="4.16667e-05" iyz="0" izz="4.16667e-05"/>
    </inertial>
  </link>
  <link name="wrist">
    <inertial>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5e-07" ixy="0" ixz="0" iyy="1.5e-06" iyz="0" izz="1.5e-06"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="3" velocity="5" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="5" lower="-2.0" upper="2.0"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="5" lower="-2.6" upper="2.6"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="wrist_joint" type="revolute">
    <parent link="link3"/>
    <child link="wrist"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="5" lower="-1.5" upper="1.5"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="wrist"/>
    <child link="tool"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
  </joint>
</robot>
