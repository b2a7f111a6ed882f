<?xml version="1.0"?>
<!-- The thesis's disk satellite as one free body (for 3D scenarios): m_O = 3000 kg, r = 0.12 m,
     I_zz = m r^2 / 2, I_xx = I_yy = m r^2 / 4 (Table 4.1), and its contact point at gamma = 0.5 rad
     on the rim (eq. 2.31) as the grapple frame, x axis into the disk: at capture it is the
     end-effector frame, eq. (4.20). -->
<robot name="satellite_disk_body">
  <link name="satellite">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3000.0"/>
      <inertia ixx="10.8" ixy="0" ixz="0" iyy="10.8" iyz="0" izz="21.6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.05"/></geometry>
      <material name="satellite_gold"><color rgba="0.85 0.65 0.2 1"/></material>
    </visual>
  </link>
  <link name="grapple"/>
  <joint name="grapple_fixed" type="fixed">
    <parent link="satellite"/><child link="grapple"/>
    <origin xyz="0.10530990742684472 0.05753106463250436 0" rpy="0 0 3.641592653589793"/>
  </joint>
</robot>
