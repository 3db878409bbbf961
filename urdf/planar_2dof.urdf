<?xml version="1.0"?>
<!--
  The satellite-manipulator system of T. Rybus (2022), "The obstacle vector field (OVF) method for
  collision-free trajectory planning of free-floating space manipulator", Tables 1 and 2.

  Planar system, motion in the XY plane, all joints about z. Load it with a planar floating base
  (pinocchio.JointModelPlanar): only m, the in-plane centre of mass and Izz enter the dynamics.
  Ixx and Iyy below are placeholders that keep the inertia tensors physically valid.

  satellite : 60 kg, Izz 1.875 kg m^2 (Table 2), frame at its centre of mass. The visual square of
              side 0.433 m is the uniform plate with that mass and Izz (60 (a^2 + a^2) / 12 = 1.875).
  joint1    : mount point P_m = [0.4, 0] m in the satellite frame, limits (-150 deg, +150 deg).
  link1     : 0.6 m, CoM at 0.3 m, 4.5 kg, Izz 0.135 kg m^2.
  joint2    : at the tip of link1, limits (-170 deg, +170 deg).
  link2     : 0.6 m, CoM at 0.3 m, 1.5 kg, Izz 0.045 kg m^2.
  end_effector : frame at the tip of link2 (P_ee).
-->
<robot name="rybus2022_planar_2dof">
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

  <joint name="end_effector_joint" type="fixed">
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>
  <link name="end_effector"/>
</robot>
