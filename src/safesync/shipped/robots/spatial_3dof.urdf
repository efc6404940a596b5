<?xml version="1.0"?>
<!--
  spatial_3dof.urdf - a generic, fully actuated RRR arm (base yaw, shoulder
  pitch, elbow pitch) used to exercise the controller in 3-D (task axes xyz).
  It is deliberately "messy" so that no code path can rely on simplifications:

  Kinematic chain (all lengths in m, angles in rad):
    base_link -joint1-> link1 : revolute, axis z (base yaw),   origin xyz="0 0 0.12"
    link1     -joint2-> link2 : revolute, axis y (shoulder pitch),
                                origin xyz="0.03 0.06 0.18" (offset off the yaw axis)
    link2     -joint3-> link3 : revolute, axis y (elbow pitch),
                                origin xyz="0.40 -0.04 0.02" rpy="0 0.1 0"
                                (the rpy is a rotation about y, so the joint-3 axis
                                stays parallel to the joint-2 axis: still a pitch joint)
    link3     -tool_joint (fixed)-> tool : origin xyz="0.35 0.01 -0.03"

  Dynamics (COM in the link frame, inertia about the COM, kg and kg m^2):
    link1: m = 2.5, COM (0.012, 0.018, 0.085),
           ixx 0.0120  iyy 0.0115  izz 0.0060  ixy 0.0004  ixz -0.0006  iyz 0.0005
    link2: m = 1.8, COM (0.19, -0.015, 0.011),
           ixx 0.0040  iyy 0.0265  izz 0.0262  ixy 0.0009  ixz -0.0012  iyz 0.0003
    link3: m = 1.1, COM (0.16, 0.008, -0.012),
           ixx 0.0018  iyy 0.0120  izz 0.0117  ixy -0.0005 ixz 0.0007  iyz -0.0002
    All tensors are positive definite and their principal moments satisfy the
    triangle inequalities (principal moments, smallest first:
    link1 0.005889 0.011375 0.012236, link2 0.003898 0.026115 0.026686,
    link3 0.001728 0.011615 0.012157).
    Every COM has three non-zero components.

  Joint limits / friction:
    joint1: effort 80 N m, velocity 3.0 rad/s, [-3.14159, 3.14159], damping 0.3
    joint2: effort 60 N m, velocity 3.0 rad/s, [-2.0, 2.0],         damping 0.2
    joint3: effort 30 N m, velocity 4.0 rad/s, [-2.6, 2.6],         damping 0.1
    No Coulomb friction (friction="0").

  base_link and tool have no <inertial> element. Gravity is NOT in the URDF
  (see spatial_3dof.yaml: gravity along -z).
-->
<robot name="spatial_3dof">
  <link name="base_link"/>

  <link name="link1">
    <inertial>
      <origin xyz="0.012 0.018 0.085" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0120" ixy="0.0004" ixz="-0.0006" iyy="0.0115" iyz="0.0005" izz="0.0060"/>
    </inertial>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.19 -0.015 0.011" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0040" ixy="0.0009" ixz="-0.0012" iyy="0.0265" iyz="0.0003" izz="0.0262"/>
    </inertial>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0.16 0.008 -0.012" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.0018" ixy="-0.0005" ixz="0.0007" iyy="0.0120" iyz="-0.0002" izz="0.0117"/>
    </inertial>
  </link>

  <link name="tool"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="80" velocity="3.0" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.3" friction="0.0"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.03 0.06 0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="60" velocity="3.0" lower="-2.0" upper="2.0"/>
    <dynamics damping="0.2" friction="0.0"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.40 -0.04 0.02" rpy="0 0.1 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="4.0" lower="-2.6" upper="2.6"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>

  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.35 0.01 -0.03" rpy="0 0 0"/>
  </joint>
</robot>
