<?xml version="1.0"?>
<!-- A 3D target satellite: a box bus (1.2 x 1.0 x 0.8 m, 400 kg) and one solar panel (2.0 x 2.4 x
     0.02 m, 60 kg) on a boom, its centre at (0.3, 1.9, 0) m, tilted 45 degrees about y. The whole
     body's inertia about its centre of mass, in the body frame, from the parts (uniform boxes):
     m = 460 kg, c = (0.0391304, 0.2478261, 0) m, products of inertia -29.74 and 9.999 kg m^2: no
     body axis is principal, so a spin about one of them tumbles. The link frame is the bus centre;
     `grapple` sits 5 cm off the bus's -x face, its z axis pointing into the bus. -->
<robot name="satellite_box">
  <link name="satellite">
    <inertial>
      <origin xyz="0.0391304347826087 0.24782608695652175 0" rpy="0 0 0"/>
      <mass value="460.0"/>
      <inertia ixx="281.8154927536231" ixy="-29.73913043478261" ixz="9.999"
               iyy="94.03098550724637" iyz="0" izz="313.17781159420286"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="1.2 1.0 0.8"/></geometry>
      <material name="gold"><color rgba="0.85 0.7 0.3 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.3 1.9 0" rpy="0 0.7853981633974483 0"/>
      <geometry><box size="2.0 2.4 0.02"/></geometry>
      <material name="panel"><color rgba="0.15 0.2 0.5 1"/></material>
    </visual>
  </link>
  <link name="grapple"/>
  <joint name="grapple_fixed" type="fixed">
    <parent link="satellite"/><child link="grapple"/>
    <origin xyz="-0.65 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
