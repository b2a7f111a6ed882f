<?xml version="1.0"?>
<!-- The thesis's two-link arm alone (Table 4.1: l = 5.59 m, m = 300 kg uniform rods), for mounting
     on a 3D spacecraft: the planar VMS of vms_planar.urdf is this arm on a free-flying base with
     the planar base's mass and inertia (models/scenarios/thesis_sim1_3d.toml). -->
<robot name="thesis_arm">
  <link name="arm_root"/>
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
  <joint name="q1" type="revolute">
    <parent link="arm_root"/><child link="link1"/>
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
