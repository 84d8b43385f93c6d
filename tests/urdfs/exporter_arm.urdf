<?xml version="1.0"?>
<!-- What exporters and ROS packages put in a URDF, on the 2-link arm of robots/planar_2link
     (same links and joints, so the same M(q), g(q)): a world link bolted by a fixed joint,
     fixed joints with <axis xyz="0 0 0"/>, two fixed adapter links between the moving ones,
     links without <inertial>, materials with colours and textures, a scaled OBJ mesh,
     <transmission>, <gazebo>, <ros2_control>. Test fixture. -->
<robot name="exporter_arm">
  <material name="orange"><color rgba="1 0.5 0 1"/></material>
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 0"/>
  </joint>
  <link name="base_link">
    <visual>
      <geometry><mesh filename="cube.obj" scale="0.1 0.1 0.05"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <geometry><mesh filename="cube.obj" scale="0.1 0.1 0.05"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0416666666666667" iyz="0" izz="0.0416666666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.5"/></geometry>
      <material name="textured"><texture filename="package://nowhere/wood.png"/></material>
    </visual>
  </link>
  <link name="adapter_a"/>
  <link name="adapter_b">
    <visual><geometry><box size="0.03 0.03 0.03"/></geometry></visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333333333333" iyz="0" izz="0.0133333333333333"/>
    </inertial>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </collision>
  </link>
  <link name="tool0"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 2 0"/>
    <limit lower="-3.2" upper="3.2" effort="60" velocity="10"/>
  </joint>
  <joint name="adapter_a_joint" type="fixed">
    <parent link="link1"/>
    <child link="adapter_a"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 0"/>
  </joint>
  <joint name="adapter_b_joint" type="fixed">
    <parent link="adapter_a"/>
    <child link="adapter_b"/>
    <axis xyz="nan nan nan"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="adapter_b"/>
    <child link="link2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="30" velocity="10"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool0"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <transmission name="shoulder_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="link1"><material>Gazebo/Orange</material></gazebo>
  <gazebo><plugin name="control" filename="libgazebo_ros2_control.so"/></gazebo>
  <ros2_control name="arm" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="shoulder"><command_interface name="effort"/><state_interface name="position"/></joint>
  </ros2_control>
</robot>
