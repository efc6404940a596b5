<?xml version="1.0"?>
<!--
  planar_2dof_other_values.urdf - test data (tests/test_model_dynamics.py).

  Same structure as robots/planar_2dof.urdf (two revolute joints about z in the
  x-y plane, joint origins along x, COMs on the link x axes, diagonal inertia
  tensors, zero products of inertia), but every non-zero number is different:
    l1 = 0.6 m, l2 = 0.9 m,
    link1: m1 = 1.2 kg, COM (0.25, 0, 0), ixx 0.0004, iyy = izz = 0.047
    link2: m2 = 0.7 kg, COM (0.5, 0, 0),  ixx 0.0002, iyy = izz = 0.051
    damping 0.11 (joint1) and 0.07 (joint2), no Coulomb friction.
  So the structural regressors W_j and W_y must be identical to those of the
  paper's arm, while zeta_j and zeta_y differ.
-->
<robot name="planar_2dof_other_values">
  <link name="base_link"/>

  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.047" iyz="0" izz="0.047"/>
    </inertial>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.051" iyz="0" izz="0.051"/>
    </inertial>
  </link>

  <link name="tool"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.11" friction="0.0"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.07" friction="0.0"/>
  </joint>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/>
  </joint>
</robot>
