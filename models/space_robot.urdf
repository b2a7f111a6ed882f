<?xml version="1.0"?>
<!-- A space robot in the style of SPART and SpaceDyn: the whole system in one URDF, its root link the
     spacecraft (a 1500 kg box, 1.6 x 1.4 x 1.2 m), a 7-DoF arm of uniform cylinders whose revolute joints
     carry no <limit> (SPART's URDFs have none), joint origins turned with rpy, and a fixed end-effector
     link. Loaded by vmscap on a free-flyer: [vms] urdf = "space_robot.urdf", ee_frame = "end_effector". -->
<robot name="space_robot">
  <link name="spacecraft">
    <inertial><origin xyz="0.02 -0.01 0.0" rpy="0 0 0"/><mass value="1500.0"/><inertia ixx="424.99999999999994" ixy="3.5" ixz="-2.0" iyy="500.0" iyz="1.2" izz="565.0000000000001"/></inertial>
    <visual><geometry><box size="1.6 1.4 1.2"/></geometry><material name="silver"><color rgba="0.75 0.75 0.8 1"/></material></visual>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 0.15" rpy="0 0 0"/><mass value="20.0"/><inertia ixx="0.18199999999999997" ixy="0" ixz="0" iyy="0.18199999999999997" iyz="0" izz="0.064"/></inertial>
    <visual><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.3"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="spacecraft"/><child link="link1"/>
    <origin xyz="0.3 0.2 0.6" rpy="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.25" rpy="0 0 0"/><mass value="18.0"/><inertia ixx="0.39704999999999996" ixy="0" ixz="0" iyy="0.39704999999999996" iyz="0" izz="0.044100000000000014"/></inertial>
    <visual><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.5"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.3" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.15" rpy="0 0 0"/><mass value="14.0"/><inertia ixx="0.12215" ixy="0" ixz="0" iyy="0.12215" iyz="0" izz="0.034300000000000004"/></inertial>
    <visual><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.3"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.5" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.25" rpy="0 0.2 0.1"/><mass value="12.0"/><inertia ixx="0.2608" ixy="0" ixz="0" iyy="0.2608" iyz="0" izz="0.021599999999999998"/></inertial>
    <visual><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.5"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.3" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 0.125" rpy="0 0 0"/><mass value="8.0"/><inertia ixx="0.04886666666666667" ixy="0" ixz="0" iyy="0.04886666666666667" iyz="0" izz="0.0144"/></inertial>
    <visual><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.25"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.5" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 0 0.125" rpy="0 0 0"/><mass value="6.0"/><inertia ixx="0.035" ixy="0" ixz="0" iyy="0.035" iyz="0" izz="0.0075000000000000015"/></inertial>
    <visual><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.25"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.25" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link7">
    <inertial><origin xyz="0 0 0.06" rpy="0 0 0"/><mass value="3.0"/><inertia ixx="0.005475000000000001" ixy="0" ixz="0" iyy="0.005475000000000001" iyz="0" izz="0.0037500000000000007"/></inertial>
    <visual><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.12"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.25" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="end_effector"/>
  <joint name="end_effector_fixed" type="fixed">
    <parent link="link7"/><child link="end_effector"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
</robot>
