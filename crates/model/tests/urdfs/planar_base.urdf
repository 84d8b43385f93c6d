<?xml version="1.0"?>
<!-- A mobile manipulator: a 20 kg base on a planar joint (x, y and yaw on the floor) carrying
     the 2-link arm of robots/planar_2link 0.3 m up. Held at its origin (locked at 0), the base
     is bolted where the joint's origin puts it and the arm has the planar arm's M(q), g(q).
     Test fixture. -->
<robot name="planar_base">
  <link name="world"/>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="20.0"/>
      <inertia ixx="0.4" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.5"/>
    </inertial>
  </link>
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
  <joint name="base_joint" type="planar">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="1 2 0" rpy="0 0 0.5"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.3"/>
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
</robot>
