<?xml version="1.0"?>
<!-- Test fixture. -->
<package format="3">
  <name>arm_description</name>
  <version>1.0.0</version>
  <description>The test arm's URDF.</description>
  <maintainer email="nobody@example.com">nobody</maintainer>
  <license>Apache-2.0</license>
</package>
