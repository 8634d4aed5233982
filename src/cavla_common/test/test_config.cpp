#include <gtest/gtest.h>

#include <cavla_common/config.hpp>
#include <cavla_common/errors.hpp>
#include <string>

using cavla::ConfigError;
using cavla::ConfigNode;

namespace {

// Runs `f` and returns the ConfigError message, failing the test when nothing is thrown.
template <typename F>
std::string config_error(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a ConfigError";
  return "";
}

const char* kCamera = R"(cameras:
  - name: front
    width: 128
    height: 96
    fx: 100.0
    fy: 101.0
    cx: 63.5
    cy: 47.5
    X_BC: {xyz: [1.0, 0.0, 0.5], rpy: [0.0, 0.0, 0.0]}
)";

std::vector<cavla::CameraModel> cameras_from(const std::string& text, const std::string& source = "cams.yaml") {
  const ConfigNode root = ConfigNode::parse(text, source);
  std::vector<cavla::CameraModel> out;
  for (const auto& node : root.child("cameras").elements()) out.push_back(cavla::camera_from_config(node));
  root.finish();
  return out;
}

}  // namespace

TEST(Config, LoadsACameraWithItsOwnIntrinsics) {
  const auto cams = cameras_from(kCamera);
  ASSERT_EQ(cams.size(), 1u);
  EXPECT_EQ(cams[0].name, "front");
  EXPECT_EQ(cams[0].width, 128);
  EXPECT_DOUBLE_EQ(cams[0].fy, 101.0);
  EXPECT_DOUBLE_EQ(cams[0].X_BC.translation().x(), 1.0);
}

TEST(Config, LoadsTheBundledTabletopCameras) {
  const auto cams = cavla::load_cameras(std::string(CAVLA_CONFIG_DIR) + "/cameras/tabletop.yaml");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[0].name, "agentview");
  EXPECT_FALSE(cams[0].X_EC.has_value());
  EXPECT_NEAR(cams[0].fovy_deg(), 45.0, 1e-9);
  EXPECT_EQ(cams[1].name, "eye_in_hand");
  EXPECT_TRUE(cams[1].X_EC.has_value());
  // The static camera looks at the table: its optical axis points down and toward -x.
  const Eigen::Vector3d z = cams[0].X_BC.linear().col(2);
  EXPECT_LT(z.z(), 0.0);
  EXPECT_LT(z.x(), 0.0);
}

TEST(Config, RejectsAnUnknownKeyNamingFileLineAndKeyPath) {
  const std::string text = std::string(kCamera) + "    exposure: 3\n";
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("cams.yaml:10:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown key 'cameras[0].exposure'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'3'"), std::string::npos) << msg;
}

TEST(Config, RejectsAnUnknownTopLevelKey) {
  const std::string msg = config_error([&] { cameras_from(std::string(kCamera) + "lens: wide\n"); });
  EXPECT_NE(msg.find("unknown key 'lens'"), std::string::npos) << msg;
}

TEST(Config, RejectsAWrongTypeNamingTheValue) {
  std::string text = kCamera;
  text.replace(text.find("width: 128"), 10, "width: wide");
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("key 'cameras[0].width'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected an integer, got 'wide'"), std::string::npos) << msg;
}

TEST(Config, RejectsAnOutOfRangeValue) {
  std::string text = kCamera;
  text.replace(text.find("fx: 100.0"), 9, "fx: -5.0");
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("key 'cameras[0].fx'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("value -5 is out of range"), std::string::npos) << msg;
}

TEST(Config, RejectsANanCameraIntrinsic) {
  std::string text = kCamera;
  text.replace(text.find("cy: 47.5"), 8, "cy: .nan");
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("cams.yaml:8:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("key 'cameras[0].cy'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("nan"), std::string::npos) << msg;
}

TEST(Config, RejectsAMissingRequiredKey) {
  std::string text = kCamera;
  text.erase(text.find("    fy: 101.0\n"), 14);
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("key 'cameras[0].fy': missing required key"), std::string::npos) << msg;
}

TEST(Config, RejectsANonUnitQuaternionPose) {
  std::string text = kCamera;
  text.replace(text.find("rpy: [0.0, 0.0, 0.0]"), 20, "quat_wxyz: [1.0, 0.5, 0.0, 0.0]");
  const std::string msg = config_error([&] { cameras_from(text); });
  EXPECT_NE(msg.find("key 'cameras[0].X_BC'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("quaternion norm"), std::string::npos) << msg;
}

TEST(Config, RejectsAmbiguousIntrinsicsAndDuplicateCameras) {
  std::string text = kCamera;
  text.insert(text.find("    fx:"), "    fovy_deg: 45\n");
  EXPECT_NE(config_error([&] { cameras_from(text); }).find("either fovy_deg or fx"), std::string::npos);
  const std::string twice = std::string(kCamera) + std::string(kCamera).substr(std::string("cameras:\n").size());
  const auto path = std::string(::testing::TempDir()) + "/twice.yaml";
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs(twice.c_str(), f);
  std::fclose(f);
  EXPECT_NE(config_error([&] { cavla::load_cameras(path); }).find("defined twice"), std::string::npos);
}

TEST(Config, ReportsSyntaxErrorsAndMissingFilesWithTheFileName) {
  EXPECT_NE(config_error([] { ConfigNode::parse("a: [1, 2\n", "broken.yaml"); }).find("broken.yaml:"),
            std::string::npos);
  EXPECT_NE(config_error([] { ConfigNode::load_file("/nonexistent/x.yaml"); }).find("/nonexistent/x.yaml"),
            std::string::npos);
}

TEST(Config, GivesChoicesRangesAndFallbacks) {
  const ConfigNode n = ConfigNode::parse("mode: joint\nrate_hz: 20\nnames: [a, b]\n");
  EXPECT_EQ(n.get_choice("mode", {"joint", "cartesian"}), "joint");
  EXPECT_EQ(n.get_in<int>("rate_hz", 1, 1000), 20);
  EXPECT_EQ(n.get<double>("missing", 2.5), 2.5);
  EXPECT_FALSE(n.get_optional<std::string>("other").has_value());
  EXPECT_EQ(n.get<std::vector<std::string>>("names").size(), 2u);
  n.finish();
  const ConfigNode bad = ConfigNode::parse("mode: polar\n");
  EXPECT_NE(config_error([&] {
              bad.get_choice("mode", {"joint", "cartesian"});
            }).find("not one of: joint, cartesian"),
            std::string::npos);
}
