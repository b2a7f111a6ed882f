<?xml version="1.0"?>
<!-- The planar post-capture system of Vyas et al. 2022 (Advances in Space Research, "Post-capture detumble
     trajectory stabilization for robotic active debris removal"), rebuilt from their public URDF
     (asr_paper_system/planarSCDetumble_no_collision.urdf): a 100 kg chaser cube (2 m, I = 66.66 kg m^2),
     a 3-link arm of 10 / 8 / 4 kg whose joints sit 1.05, 0.9, 0.7 m apart (the end-effector 0.3 m beyond
     the third), the centres of mass 0.45, 0.35, 0.15 m along each link, and a 0.1 kg end-effector link.
     Their arm moves in the x-z plane about y; here the same system lies in vmscap's x-y plane, turned
     by the proper rotation (x, y, z) -> (x, z, -y): a joint angle about their +y is minus the angle
     about z here. Their joints carry no <limit>; the paper's 0.5 N m is each joint's effort here.
     Their joint damping (0.1 N m s) is left out: vmscap's joints are ideal. Base: vmscap's planar
     chain x_b -> y_b -> theta0 (world-axis translation of the cube's centre, its angle). -->
<robot name="vyas_planar">
  <link name="world"/>
  <link name="base_x"/>
  <link name="base_y"/>
  <link name="chaser">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="100.0"/>
      <inertia ixx="66.66" ixy="0" ixz="0" iyy="66.66" iyz="0" izz="66.66"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="2 2 2"/></geometry>
      <material name="chaser_blue"><color rgba="0.5 0.82 1.0 0.5"/></material></visual>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0.45 0 0" rpy="0 0 0"/><mass value="10.0"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.5396" iyz="0" izz="0.5396"/></inertial>
    <visual><origin xyz="0.45 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.8"/></geometry>
      <material name="arm_blue"><color rgba="0.5 0.7 1.0 1"/></material></visual>
  </link>
  <link name="link_2">
    <inertial><origin xyz="0.35 0 0" rpy="0 0 0"/><mass value="8.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.245" iyz="0" izz="0.245"/></inertial>
    <visual><origin xyz="0.35 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.6"/></geometry>
      <material name="arm_blue"><color rgba="0.5 0.7 1.0 1"/></material></visual>
  </link>
  <link name="link_3">
    <inertial><origin xyz="0.15 0 0" rpy="0 0 0"/><mass value="4.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.01583" iyz="0" izz="0.01583"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry>
      <material name="arm_blue"><color rgba="0.5 0.7 1.0 1"/></material></visual>
  </link>
  <link name="link_ee">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="ee"/>
  <joint name="x_b" type="prismatic"><parent link="world"/><child link="base_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
  <joint name="y_b" type="prismatic"><parent link="base_x"/><child link="base_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
  <joint name="theta0" type="revolute"><parent link="base_y"/><child link="chaser"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/></joint>
  <!-- their Joint_1 sits 1.05 m along the cube's z (here y), the arm along it at zero angles -->
  <joint name="q1" type="revolute"><parent link="chaser"/><child link="link_1"/>
    <origin xyz="0 1.05 0" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="0.5" velocity="1e6"/></joint>
  <joint name="q2" type="revolute"><parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1e6" upper="1e6" effort="0.5" velocity="1e6"/></joint>
  <joint name="q3" type="revolute"><parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1e6" upper="1e6" effort="0.5" velocity="1e6"/></joint>
  <joint name="ee_link_fixed" type="fixed"><parent link="link_3"/><child link="link_ee"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/></joint>
  <joint name="ee_fixed" type="fixed"><parent link="link_ee"/><child link="ee"/>
    <origin xyz="0 0 0" rpy="0 0 0"/></joint>
</robot>
