<?xml version="1.0"?>
<!--
  The arm of T. Rybus (2022), Tables 1 and 2, with a third link: a generic 3-DoF planar arm on
  a free-floating satellite (not from the paper). Load it with a planar floating base.

  satellite, joint1, link1, joint2, link2: as in planar_2dof.urdf.
  joint3    : at the tip of link2, limits (-2.5, +2.5) rad.
  link3     : 0.3 m, CoM at 0.15 m, 1.5 kg, Izz 0.0113 kg m^2.
  end_effector : frame at the tip of link3.

  The light third link makes the paper's torque gain g_u = 50 too stiff for RK4 at
  t_RK = 1 ms (the planner reports `diverged`); g_u = 20 plans.
-->
<robot name="planar_3dof">
  <link name="satellite">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="60.0"/>
      <inertia ixx="1.875" ixy="0" ixz="0" iyy="1.875" iyz="0" izz="1.875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.433 0.433 0.1"/></geometry>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="satellite"/>
    <child link="link1"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="100" velocity="100"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="4.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.135" iyz="0" izz="0.135"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.6"/></geometry>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="100" velocity="100"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.045" iyz="0" izz="0.045"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.6"/></geometry>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.6 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="100"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0113" iyz="0" izz="0.0113"/></inertial>
  </link>
  <joint name="end_effector_joint" type="fixed">
    <parent link="link3"/><child link="end_effector"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="end_effector"/>
</robot>
