<?xml version="1.0"?>
<!-- The 2-link arm of robots/planar_2link with a tool flange on a wrist joint at its tip, and a
     tool frame on a roll joint after it, neither with an <inertial>: two moving links with no
     mass at the end of the chain (nothing for a wrist torque to accelerate). Held, they are
     the planar arm. Test fixture. -->
<robot name="massless_tip">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0416666666666667" iyz="0" izz="0.0416666666666667"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333333333333" iyz="0" izz="0.0133333333333333"/>
    </inertial>
  </link>
  <link name="flange"/>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="60" velocity="10"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="30" velocity="10"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="link2"/>
    <child link="flange"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="5" velocity="10"/>
  </joint>
  <joint name="roll" type="revolute">
    <parent link="flange"/>
    <child link="tool"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.1" upper="1.5" effort="5" velocity="10"/>
  </joint>
</robot>
