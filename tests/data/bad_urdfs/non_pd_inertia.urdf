<?xml version="1.0"?>
<!-- BAD: the moving link's rotational inertia is NOT positive definite:
     ixx = iyy = izz = 1, ixy = 2 -> eigenvalues -1, 1, 3. -->
<robot name="non_pd_inertia">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="5" lower="-3.14159" upper="3.14159"/>
  </joint>
</robot>
