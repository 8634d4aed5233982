<?xml version="1.0"?>
<package format="3">
  <name>cavla_waypoints</name>
  <version>0.1.0</version>
  <description>Robot model (URDF, KDL), IK, Ipopt waypoint smoothing and trajectory validation for 3D-CAVLA action chunks.</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>eigen</depend>
  <depend>orocos_kdl</depend>
  <depend>kdl_parser</depend>
  <depend>urdfdom</depend>
  <depend>coinor-libipopt-dev</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
