<?xml version="1.0"?>
<!-- The 200 kg box satellite of issue 20, item 1 (0.8 x 0.7 x 0.6 m, uniform); the grapple fixture 5 cm
     off its -x face, its z axis into the bus. -->
<robot name="box_satellite_200">
  <link name="satellite"><inertial><origin xyz="0 0 0"/><mass value="200.0"/><inertia ixx="14.166666666666664" ixy="0" ixz="0" iyy="16.666666666666668" iyz="0" izz="18.833333333333336"/></inertial></link>
  <link name="grapple"/>
  <joint name="grapple_fixed" type="fixed"><parent link="satellite"/><child link="grapple"/><origin xyz="-0.45 0 0" rpy="0 1.5707963267948966 0"/></joint>
</robot>
