<?xml version="1.0"?>
<package format="3">
  <name>cavla_roi</name>
  <version>0.1.0</version>
  <description>Task-aware region of interest for 3D-CAVLA: entities from instructions, detectors (segmentation, mask files), the gripper mask from forward kinematics, ROI masks on the patch grid (tracking and the point-cloud detector follow).</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>eigen</depend>
  <depend>nlohmann-json3-dev</depend>
  <depend>cavla_depth</depend>
  <depend>cavla_waypoints</depend>
  <depend>opencv</depend>
  <depend>libpcl-dev</depend>
  <test_depend>cavla_sim</test_depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
