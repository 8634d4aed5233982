<?xml version="1.0"?>
<package format="3">
  <name>cavla_roi</name>
  <version>0.1.0</version>
  <description>Task-aware region of interest for 3D-CAVLA: entities from instructions (detection, tracking and ROI masks follow).</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>eigen</depend>
  <depend>nlohmann-json3-dev</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
