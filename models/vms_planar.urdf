<?xml version="1.0"?>
<!-- Planar vehicle-manipulator system of the thesis, Table 4.1 (ERA arm on the ISS mass).
     Generalized coordinates p = (x_b, y_b, theta0, q1, q2): the base's planar motion is an explicit
     prismatic-x -> prismatic-y -> revolute-z chain of massless links, so that Pinocchio's q and v are
     exactly the thesis's p and p-dot (world-frame base translation, absolute base angle).
     Base: disk, m_b = 419725 kg, r = 0.12 m (I_zz = m r^2 / 2, I_xx = I_yy = m r^2 / 4).
     Links: uniform rods, l = 5.59 m, m = 300 kg, centre of mass at mid-length, I = m l^2 / 12.
     The arm's first joint sits at the base's centre of mass, as in Fig. 2.6. -->
<robot name="vms_planar">
  <link name="world"/>
  <link name="base_x"/>
  <link name="base_y"/>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="419725.0"/>
      <inertia ixx="1511.01" ixy="0" ixz="0" iyy="1511.01" iyz="0" izz="3022.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.05"/></geometry>
      <material name="base_grey"><color rgba="0.6 0.6 0.65 1"/></material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="2.795 0 0" rpy="0 0 0"/>
      <mass value="300.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="781.2025" iyz="0" izz="781.2025"/>
    </inertial>
    <visual>
      <origin xyz="2.795 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="5.59"/></geometry>
      <material name="arm_blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="2.795 0 0" rpy="0 0 0"/>
      <mass value="300.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="781.2025" iyz="0" izz="781.2025"/>
    </inertial>
    <visual>
      <origin xyz="2.795 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="5.59"/></geometry>
      <material name="arm_green"><color rgba="0.2 0.7 0.4 1"/></material>
    </visual>
  </link>
  <link name="ee"/>

  <joint name="x_b" type="prismatic">
    <parent link="world"/><child link="base_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="y_b" type="prismatic">
    <parent link="base_x"/><child link="base_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="theta0" type="revolute">
    <parent link="base_y"/><child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="q1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="q2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="5.59 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="ee_fixed" type="fixed">
    <parent link="link2"/><child link="ee"/>
    <origin xyz="5.59 0 0" rpy="0 0 0"/>
  </joint>
</robot>
