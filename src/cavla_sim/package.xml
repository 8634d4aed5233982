<?xml version="1.0"?>
<package format="3">
  <name>cavla_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo tabletop bench: scenes from BDDL tasks and headless RGB-D cameras with metric depth (the arm, expert and evaluation follow).</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>cavla_waypoints</depend>
  <depend>mujoco</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
