<?xml version="1.0"?>
<!-- A turntable whose inertia breaks the triangle inequality: ixx = 0.01 > iyy + izz = 0.0021. Test fixture. -->
<robot name="impossible_inertia">
  <link name="base"/>
  <link name="table">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/>
    <child link="table"/>
    <axis xyz="0 0 1"/>
    <limit effort="50" velocity="20"/>
  </joint>
</robot>
