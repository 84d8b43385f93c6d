<?xml version="1.0"?>
<!-- A xacro file saved as .urdf, as published description packages ship them: macros,
     properties, ${...} expressions and $(arg ...) substitutions. Test fixture. -->
<robot name="xacro_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:property name="l1" value="0.5"/>
  <xacro:macro name="rod" params="name length mass">
    <link name="${name}">
      <inertial>
        <origin xyz="${length/2} 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="0.0004" ixy="0" ixz="0" iyy="${mass*length*length/12}" iyz="0" izz="${mass*length*length/12}"/>
      </inertial>
    </link>
  </xacro:macro>
  <link name="$(arg prefix)base"/>
  <xacro:rod name="$(arg prefix)link1" length="${l1}" mass="2.0"/>
  <joint name="$(arg prefix)shoulder" type="revolute">
    <parent link="$(arg prefix)base"/>
    <child link="$(arg prefix)link1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="60" velocity="10"/>
  </joint>
</robot>
