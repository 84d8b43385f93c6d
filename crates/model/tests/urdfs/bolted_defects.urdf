<?xml version="1.0"?>
<!-- The 2-link arm of robots/planar_2link on a base plate, with defects where nothing moves:
     the root link's inertia breaks the triangle inequality, the plate bolted to it has a
     negative principal moment, an antenna bolted to the plate (a chain of two fixed joints)
     has a NaN mass, and a camera on a tilt joint has an impossible inertia too (it matters
     while the tilt moves, and not once it is held). M(q) and g(q) of shoulder and elbow are the
     planar arm's. Test fixture. -->
<robot name="bolted_defects">
  <link name="base">
    <inertial>
      <mass value="5.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <link name="plate">
    <inertial>
      <origin xyz="0 0 0.01"/>
      <mass value="1.0"/>
      <inertia ixx="-0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="antenna">
    <inertial>
      <mass value="nan"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="camera">
    <inertial>
      <origin xyz="0.02 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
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
  <joint name="plate_mount" type="fixed">
    <parent link="base"/>
    <child link="plate"/>
    <origin xyz="0 0 0.02"/>
  </joint>
  <joint name="mast" type="fixed">
    <parent link="plate"/>
    <child link="mast_link"/>
    <origin xyz="-0.1 0 0"/>
  </joint>
  <joint name="antenna_mount" type="fixed">
    <parent link="mast_link"/>
    <child link="antenna"/>
    <origin xyz="0 0 0.3"/>
  </joint>
  <joint name="camera_tilt" type="revolute">
    <parent link="plate"/>
    <child link="camera"/>
    <origin xyz="0 0.2 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="plate"/>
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
  <link name="mast_link"/>
</robot>
