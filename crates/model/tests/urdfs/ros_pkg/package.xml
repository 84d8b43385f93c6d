<?xml version="1.0"?>
<!-- A ROS package holding its URDF and meshes (ros_pkg/urdf, ros_pkg/meshes). Test fixture. -->
<package format="3">
  <name>ros_pkg</name>
  <version>1.0.0</version>
  <description>A one-joint arm whose meshes are package:// URIs of its own package.</description>
  <maintainer email="nobody@example.com">nobody</maintainer>
  <license>Apache-2.0</license>
</package>
