<?xml version="1.0"?>
<!--
  small_planar_2dof.urdf (test data, issue 7): the paper's planar arm shrunk to links of
  0.1 m and 0.2 m (uniform thin rods, masses 0.06 kg and 0.04 kg), both joints about z,
  effort 2 N m, velocity 6 rad/s. A config copied from the paper's tuned scenario diverges on it.
-->
<robot name="small_planar_2dof">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="7.5e-07" ixy="0" ixz="0" iyy="5e-05" iyz="0" izz="5e-05"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="5e-07" ixy="0" ixz="0" iyy="0.000133333" iyz="0" izz="0.000133333"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2" velocity="6" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2" velocity="6" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.001" friction="0.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
