<?xml version="1.0"?>
<!-- The 2-link arm of robots/planar_2link (same links and joints, so the same M(q), g(q)) with
     the annotations Drake adds to a URDF, and no xmlns:drake declaration: prefixed attributes,
     a prefixed element inside a collision and a prefixed element at robot level that shares a
     URDF element's local name (<drake:joint>). urdfdom and Pinocchio ignore all of them.
     Test fixture. -->
<robot name="drake_annotated">
  <link name="base"/>
  <link name="link1" drake:tag="upper">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0416666666666667" iyz="0" izz="0.0416666666666667"/>
    </inertial>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.5"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.5"/>
        <drake:hunt_crossley_dissipation value="1.25"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333333333333" iyz="0" izz="0.0133333333333333"/>
    </inertial>
    <collision drake:declare_convex="">
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="60" velocity="10"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="30" velocity="10"/>
    <drake:rotor_inertia value="0.001"/>
  </joint>
  <drake:joint name="tool_planar" type="planar">
    <parent link="link2"/>
    <child link="link2"/>
  </drake:joint>
  <drake:collision_filter_group name="arm">
    <drake:member link="link1"/>
    <drake:member link="link2"/>
    <drake:ignored_collision_filter_group name="arm"/>
  </drake:collision_filter_group>
</robot>
