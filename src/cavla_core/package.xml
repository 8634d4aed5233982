<?xml version="1.0"?>
<package format="3">
  <name>cavla_core</name>
  <version>0.1.0</version>
  <description>The 3D-CAVLA policy in libtorch: chain-of-thought narratives (cache, decomposer, OpenAI-compatible LLM client), text, vision, proprioception and depth tokens, TA-ROI pooling, a parallel-decoded SE(3) action chunk, LoRA, training and inference.</description>
  <maintainer email="maintainers@users.noreply.dcavlaworkspace.example">3D-CAVLA maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>cavla_common</depend>
  <depend>cavla_depth</depend>
  <depend>eigen</depend>
  <depend>nlohmann-json3-dev</depend>
  <depend>libcpp-httplib-dev</depend>
  <depend>libtorch-dev</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
