<?xml version="1.0"?>
<!-- The 2-link arm of robots/planar_2link with two frames a CAD exporter adds at the tip:
     1e-8 kg links with tensors no body can have (one breaks the triangle inequality, one has a
     negative moment). They move, but their tensors are 1e-12 kg·m² against M(q)'s 1e-2: no
     repair can matter. Test fixture. -->
<robot name="dummy_frames">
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
  <link name="tool_frame">
    <inertial>
      <mass value="1e-8"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="5e-12"/>
    </inertial>
  </link>
  <link name="imu_frame">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0.3 0"/>
      <mass value="1e-8"/>
      <inertia ixx="-2e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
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
  <joint name="tool_mount" type="fixed">
    <parent link="link2"/>
    <child link="tool_frame"/>
    <origin xyz="0.4 0 0"/>
  </joint>
  <joint name="imu_mount" type="fixed">
    <parent link="link2"/>
    <child link="imu_frame"/>
  </joint>
</robot>
