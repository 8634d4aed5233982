#include <gtest/gtest.h>

#include <cavla_common/config.hpp>
#include <cavla_sim/errors.hpp>
#include <cavla_sim/renderer.hpp>
#include <cavla_sim/scene.hpp>

namespace {

const std::string kConfig = CAVLA_CONFIG_DIR;

struct Fixture {
  cavla::Scene scene;
  std::unique_ptr<cavla::Renderer> renderer;
};

Fixture& bench() {
  static Fixture f = [] {
    Fixture x;
    const auto catalog = cavla::Catalog::load(kConfig + "/sim/objects.yaml");
    std::vector<cavla::CameraModel> cams;
    for (const auto& c : cavla::load_cameras(kConfig + "/cameras/tabletop.yaml")) {
      if (!c.X_EC) cams.push_back(c);
    }
    const auto task = cavla::load_bddl(std::string(CAVLA_TEST_DATA_DIR) +
                                       "/tasks/libero_object/pick_up_the_ketchup_and_place_it_in_the_basket.bddl");
    x.scene = cavla::build_scene(task, catalog, cams, 5);
    x.renderer = std::make_unique<cavla::Renderer>(x.scene.mjcf, 256, 256);
    return x;
  }();
  return f;
}

}  // namespace

TEST(Renderer, DerivesTheConfiguredCameraModelExactly) {
  const auto& configured = bench().scene.cameras.front();
  const auto derived = bench().renderer->camera_model("agentview", configured.width, configured.height);
  EXPECT_NEAR(derived.fx, configured.fx, 1e-6);
  EXPECT_NEAR(derived.cx, configured.cx, 1e-9);
  EXPECT_TRUE(derived.X_BC.isApprox(configured.X_BC, 1e-6));
}

TEST(Renderer, TableDepthIsMetricWithinTwoMillimetres) {
  auto& b = bench();
  const auto cam = b.renderer->camera_model("agentview", 128, 128);
  const auto frame = b.renderer->render("agentview", 128, 128);
  const int table = [&] {
    const auto& names = b.renderer->segment_names();
    return static_cast<int>(std::find(names.begin(), names.end(), "table") - names.begin());
  }();
  int checked = 0;
  double worst = 0.0;
  for (int v = 0; v < 128; v += 4) {
    for (int u = 0; u < 128; u += 4) {
      if (frame.segmentation->at(v, u) != table) continue;
      // The ray through the pixel centre meets the table top z = 0 at depth Z (OpenCV frame).
      const Eigen::Vector3d d_C((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      const Eigen::Vector3d d_B = cam.X_BC.linear() * d_C;
      const double Z = -cam.X_BC.translation().z() / d_B.z();
      // Only pixels whose ray meets the top well inside its edges (the front face is table too).
      const Eigen::Vector3d hit = cam.X_BC.translation() + Z * d_B;
      if (std::abs(hit.x() - 0.55) > 0.37 || std::abs(hit.y()) > 0.57) continue;
      worst = std::max(worst, std::abs(frame.depth.at(v, u) - Z));
      ++checked;
    }
  }
  EXPECT_GT(checked, 200);
  EXPECT_LT(worst, 0.002) << "checked " << checked << " table pixels";
}

TEST(Renderer, AKnownTablePointProjectsToThePixelTheRendererShows) {
  auto& b = bench();
  const auto cam = b.renderer->camera_model("agentview", 128, 128);
  const auto frame = b.renderer->render("agentview", 128, 128);
  const auto& names = b.renderer->segment_names();
  // The top centre of every object, projected with the camera model, lands on that object.
  int hits = 0;
  for (const auto& o : b.scene.objects) {
    const int body = static_cast<int>(std::find(names.begin(), names.end(), o.name) - names.begin());
    const Eigen::Vector3d p_C = cam.X_BC.inverse() * (o.X_BO.translation() + Eigen::Vector3d(0, 0, 0.02));
    const int u = static_cast<int>(std::lround(cam.fx * p_C.x() / p_C.z() + cam.cx));
    const int v = static_cast<int>(std::lround(cam.fy * p_C.y() / p_C.z() + cam.cy));
    ASSERT_TRUE(u >= 0 && u < 128 && v >= 0 && v < 128) << o.name;
    hits += frame.segmentation->at(v, u) == body ? 1 : 0;
  }
  EXPECT_GE(hits, static_cast<int>(b.scene.objects.size()) - 1) << "objects may hide one another";
}

TEST(Renderer, RefusesAnUnknownCameraNamingTheKnownOnes) {
  try {
    bench().renderer->render("overhead", 64, 64);
    FAIL() << "expected SimError";
  } catch (const cavla::SimError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown camera 'overhead' (the scene has: agentview)"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(bench().renderer->render("agentview", 4096, 64), cavla::SimError);
}
