<?xml version="1.0"?>
<!-- A 2-link arm turning about +y whose links are point masses at their own origins (zero
     tensors, COM at the origin), as simple exporters and hand-written models give them:
     link1 (m1 = 2 kg) sits on the shoulder axis and link2 (m2 = 1 kg) on the elbow axis, 0.5 m
     out. As written M(q) = [[m2 l1^2, 0], [0, 0]] is singular: nothing resists the elbow.
     Test fixture. -->
<robot name="point_masses">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <mass value="2.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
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
</robot>
