<?xml version="1.0"?>
<package format="3">
  <name>cavla_bridge</name>
  <version>0.1.0</version>
  <description>Fast DDS bridge to external controllers, wire-compatible with ROS 2 (fastddsgen -typeros2), with the controller-side library and watchdogs.</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <buildtool_depend>fastddsgen</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>eigen</depend>
  <depend>fastcdr</depend>
  <depend>fastrtps</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
