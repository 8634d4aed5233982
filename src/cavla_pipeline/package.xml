<?xml version="1.0"?>
<package format="3">
  <name>cavla_pipeline</name>
  <version>0.1.0</version>
  <description>The `cavla` command line and, as the workspace grows, the deployable policy-to-trajectory loop.</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>cavla_waypoints</depend>
  <depend>cavla_sim</depend>
  <depend>cavla_depth</depend>
  <depend>cavla_bridge</depend>
  <depend>cavla_roi</depend>
  <depend>cavla_core</depend>
  <depend>cli11</depend>
  <depend>opencv</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
