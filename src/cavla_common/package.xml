<?xml version="1.0"?>
<package format="3">
  <name>cavla_common</name>
  <version>0.1.0</version>
  <description>Types, frames, configs, errors, logging, HDF5 episodes and BDDL tasks shared by every 3D-CAVLA package.</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>eigen</depend>
  <depend>nlohmann-json-dev</depend>
  <depend>spdlog</depend>
  <depend>yaml-cpp</depend>
  <depend>hdf5</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
