<?xml version="1.0"?>
<!-- A user's own whole space robot (issue 20, item 1): a 1000 kg box spacecraft as the root link and a
     five-joint arm of uniform cylinders, revolute joints without <limit>, a fixed end-effector link. -->
<robot name="box_robot_5">
  <link name="spacecraft"><inertial><origin xyz="0 0 0"/><mass value="1000.0"/><inertia ixx="203.33333333333334" ixy="0" ixz="0" iyy="246.66666666666666" iyz="0" izz="283.3333333333333"/></inertial></link>
  <link name="link1"><inertial><origin xyz="0 0 0.1"/><mass value="12.0"/><inertia ixx="0.054700000000000006" ixy="0" ixz="0" iyy="0.054700000000000006" iyz="0" izz="0.029400000000000006"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="spacecraft"/><child link="link1"/><origin xyz="0.4 0.0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.3"/><mass value="10.0"/><inertia ixx="0.309" ixy="0" ixz="0" iyy="0.309" iyz="0" izz="0.018"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link3"><inertial><origin xyz="0 0 0.25"/><mass value="8.0"/><inertia ixx="0.17166666666666666" ixy="0" ixz="0" iyy="0.17166666666666666" iyz="0" izz="0.010000000000000002"/></inertial></link>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.6" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link4"><inertial><origin xyz="0 0 0.1"/><mass value="4.0"/><inertia ixx="0.015833333333333335" ixy="0" ixz="0" iyy="0.015833333333333335" iyz="0" izz="0.005000000000000001"/></inertial></link>
  <joint name="joint4" type="revolute"><parent link="link3"/><child link="link4"/><origin xyz="0 0 0.5" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link5"><inertial><origin xyz="0 0 0.075"/><mass value="2.0"/><inertia ixx="0.004549999999999999" ixy="0" ixz="0" iyy="0.004549999999999999" iyz="0" izz="0.0016"/></inertial></link>
  <joint name="joint5" type="revolute"><parent link="link4"/><child link="link5"/><origin xyz="0 0 0.2" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="end_effector"/>
  <joint name="ee_fixed" type="fixed"><parent link="link5"/><child link="end_effector"/><origin xyz="0 0 0.15"/></joint>
</robot>
