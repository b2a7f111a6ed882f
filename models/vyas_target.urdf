<?xml version="1.0"?>
<!-- Vyas et al. 2022's target: 50 kg, I = 3 kg m^2 about every axis (their TargetSC), its centre 0.35 m
     beyond the end-effector: here a disk of radius 0.35 m on vmscap's planar chain (x_O, y_O, theta_O),
     grasped on its rim (contact_angle 0 puts the centre 0.35 m along the last link, as their fixed
     joint does). -->
<robot name="vyas_target">
  <link name="world"/>
  <link name="satellite_x"/>
  <link name="satellite_y"/>
  <link name="satellite">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="50.0"/>
      <inertia ixx="3" ixy="0" ixz="0" iyy="3" iyz="0" izz="3"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.6 0.6 0.6"/></geometry>
      <material name="target_red"><color rgba="1 0.3 0.3 0.5"/></material></visual>
  </link>
  <joint name="x_O" type="prismatic"><parent link="world"/><child link="satellite_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
  <joint name="y_O" type="prismatic"><parent link="satellite_x"/><child link="satellite_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
  <joint name="theta_O" type="revolute"><parent link="satellite_y"/><child link="satellite"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
</robot>
