<?xml version="1.0"?>
<!-- The paper's second-order plant m y'' + b y' + k y = u as a 1-DOF prismatic arm.
     The slider moves along +x, so gravity (along -z) does not act on the joint. The mass m is
     the slider's; the scene may override it, and supplies the spring k; b is the URDF damping
     (0 here; scenes set it). -->
<robot name="paper_plant">
  <link name="ground"/>
  <link name="slider">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </visual>
  </link>
  <joint name="y" type="prismatic">
    <parent link="ground"/>
    <child link="slider"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <!-- effort="0": no torque limit, as the paper plant has none (a limit would turn the
         instability above m̂ = 2m into a bounded, saturated limit cycle). -->
    <limit lower="-100" upper="100" effort="0" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
