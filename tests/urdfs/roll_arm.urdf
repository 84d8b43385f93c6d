<?xml version="1.0"?>
<!-- A 2-DOF arm whose wrist rolls a thin rod about its own axis, a rod written with a zero
     principal moment about that axis (ixx = 0), as exporters write slender links: M(q) is then
     singular on the roll joint (Pinocchio's crba is finite; any forward dynamics is not).
     Shoulder about y, the 0.5 m, 1 kg rod along x. Test fixture. -->
<robot name="roll_arm">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
  </link>
  <link name="rod">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0208333333333333" iyz="0" izz="0.0208333333333333"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/>
  </joint>
  <joint name="roll" type="revolute">
    <parent link="upper"/>
    <child link="rod"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="10"/>
  </joint>
</robot>
