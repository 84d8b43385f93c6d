<?xml version="1.0"?>
<!-- The 2-link arm of robots/planar_2link with what urdfdom and Pinocchio load but urdf-rs
     rejects, all of it drawing or hardware detail: a five-number rgba (as a published arm
     ships it), a texture without a file, a three-number rgba on a top-level material, a visual
     box with two sizes, a calibration that is not a number, a safety controller without
     k_velocity. Test fixture. -->
<robot name="cosmetic_defects">
  <link name="base">
    <visual>
      <geometry><cylinder radius="0.05" length="0.02"/></geometry>
      <material name="dark_grey"><color rgba="0.15 0.15 0.15 0 1"/></material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0416666666666667" iyz="0" izz="0.0416666666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.04"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.5 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="skin"><texture/></material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333333333333" iyz="0" izz="0.0133333333333333"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="60" velocity="10"/>
    <calibration rising="zero"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="30" velocity="10"/>
    <safety_controller soft_lower_limit="-3" soft_upper_limit="3"/>
  </joint>
  <material name="orange"><color rgba="1 0.5 0"/></material>
</robot>
