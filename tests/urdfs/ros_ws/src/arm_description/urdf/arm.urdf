<?xml version="1.0"?>
<!-- A one-joint arm in a ROS workspace whose mesh package is found by the <name> in its
     package.xml (ros_ws/src/arm_meshes_v2 is package arm_meshes). Test fixture. -->
<robot name="ros_arm">
  <link name="base"/>
  <link name="rod">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/>
    </inertial>
    <visual><geometry><mesh filename="package://arm_meshes/meshes/rod.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://arm_meshes/meshes/rod.obj"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="rod"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>
