<?xml version="1.0"?>
<!-- A 2-link arm turning about +y whose second link has mass 0 and a non-zero inertia, as some
     exporters write a motor rotor or a flange: Pinocchio and MuJoCo keep its rotational inertia.
     Link 1: a rod, m1 = 2 kg, COM at 0.25 m, Iyy = m1 l1^2 / 12 = 0.0416666... (l1 = 0.5 m).
     Link 2: m2 = 0, Iyy = J = 0.01 kg m^2 (with Ixx = Izz = 0.006 so the tensor is legal).
     Closed form: M = [[m1 lc1^2 + I1 + J, J], [J, J]], independent of q. Test fixture. -->
<robot name="massless_inertia">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0416666666666667" iyz="0" izz="0.0416666666666667"/>
    </inertial>
  </link>
  <link name="rotor">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.006"/>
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
    <child link="rotor"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="30" velocity="10"/>
  </joint>
</robot>
