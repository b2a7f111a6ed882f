<?xml version="1.0"?>
<!-- The thesis's tumbling satellite: a disk of mass m_O = 3000 kg and radius r = 0.12 m (Table 4.1),
     I_zz = m r^2 / 2, I_xx = I_yy = m r^2 / 4, on its own planar chain psi = (x_O, y_O, theta_O):
     prismatic-x -> prismatic-y -> revolute-z, world-frame translation of the centre. The contact point
     r (cos gamma, sin gamma) in the satellite frame (eq. 2.31) is added at load time from the scenario's
     contact_angle, since gamma belongs to the capture case, not to the satellite. -->
<robot name="satellite_disk">
  <link name="world"/>
  <link name="satellite_x"/>
  <link name="satellite_y"/>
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
  <joint name="x_O" type="prismatic">
    <parent link="world"/><child link="satellite_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="y_O" type="prismatic">
    <parent link="satellite_x"/><child link="satellite_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
  <joint name="theta_O" type="revolute">
    <parent link="satellite_y"/><child link="satellite"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e6"/>
  </joint>
</robot>
