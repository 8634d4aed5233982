<?xml version="1.0"?>
<package format="3">
  <name>cavla_depth</name>
  <version>0.1.0</version>
  <description>Metric point clouds from RGB-D for 3D-CAVLA: back-projection, PCL filtering, seeded sampling, and the PointNet depth encoder (libtorch, optional target cavla_depth_encoder).</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>eigen</depend>
  <depend>libpcl-dev</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
