<?xml version="1.0"?>
<!-- A ROS package whose folder is not called by its name (a versioned checkout). Test fixture. -->
<package format="3">
  <name>arm_meshes</name>
  <version>2.0.0</version>
  <description>Meshes of the test arm.</description>
  <maintainer email="nobody@example.com">nobody</maintainer>
  <license>Apache-2.0</license>
</package>
