<?xml version="1.0"?>
<!--
  planar_2dof.urdf - the planar 2-DoF arm of "Safe Task Space Synchronization
  with Time-Delayed Information" (Section IV).

  Kinematics: two revolute joints about z, the arm moves in the x-y plane.
    joint1: base_link -> link1, origin 0.
    joint2: link1 -> link2, origin xyz="0.85 0 0"      (l1 = 0.85 m)
    tool_joint (fixed): link2 -> tool, origin xyz="1.3 0 0"  (l2 = 1.3 m)
  Tip: p = [l1 cos q1 + l2 cos(q1+q2), l1 sin q1 + l2 sin(q1+q2)].

  Dynamics: each link is a uniform thin rod along its own x axis,
  rod radius r = 0.01 m (only so that the inertia tensor is positive definite).
    link1: m1 = 0.558 kg, COM at (0.425, 0, 0),
           izz = iyy = m1 l1^2 / 12 = 0.03359625 kg m^2,
           ixx = m1 r^2 / 2 = 0.0000279 kg m^2.
    link2: m2 = 0.291 kg, COM at (0.65, 0, 0),
           izz = iyy = m2 l2^2 / 12 = 0.0409825 kg m^2,
           ixx = m2 r^2 / 2 = 0.00001455 kg m^2.
    Off-diagonal products of inertia are 0.
  Joints: effort limit 50 N m, velocity limit 10 rad/s,
          position limits [-3.14159, 3.14159] rad, viscous damping 0.05 N m s/rad,
          no Coulomb friction.

  base_link and tool carry no <inertial> element on purpose (base_link is
  welded to the world, tool is a massless marker frame).

  Gravity is NOT part of the URDF: the arm hangs in a vertical plane with
  gravity along -y, which is set in planar_2dof.yaml.
-->
<robot name="planar_2dof">
  <link name="base_link"/>

  <link name="link1">
    <inertial>
      <origin xyz="0.425 0 0" rpy="0 0 0"/>
      <mass value="0.558"/>
      <inertia ixx="0.0000279" ixy="0" ixz="0" iyy="0.03359625" iyz="0" izz="0.03359625"/>
    </inertial>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.65 0 0" rpy="0 0 0"/>
      <mass value="0.291"/>
      <inertia ixx="0.00001455" ixy="0" ixz="0" iyy="0.0409825" iyz="0" izz="0.0409825"/>
    </inertial>
  </link>

  <link name="tool"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.85 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="50" velocity="10" lower="-3.14159" upper="3.14159"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.3 0 0" rpy="0 0 0"/>
  </joint>
</robot>
