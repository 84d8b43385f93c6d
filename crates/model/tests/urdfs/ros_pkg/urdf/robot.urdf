<?xml version="1.0"?>
<!-- A URDF inside its ROS package, its meshes named package://ros_pkg/...: found from the
     file's own folder however its path is typed (robot.urdf from ros_pkg/urdf, or a relative
     path from elsewhere). Test fixture. -->
<robot name="ros_pkg_arm">
  <link name="base">
    <visual><geometry><mesh filename="package://ros_pkg/meshes/cube.obj" scale="0.1 0.1 0.1"/></geometry></visual>
  </link>
  <link name="arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="package://ros_pkg/meshes/cube.obj" scale="0.4 0.05 0.05"/></geometry></visual>
    <collision><geometry><mesh filename="package://ros_pkg/meshes/cube.obj" scale="0.4 0.05 0.05"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
</robot>
