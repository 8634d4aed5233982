#include <gtest/gtest.h>

#include <cavla_common/episode.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_depth/point_cloud.hpp>
#include <cmath>
#include <limits>

namespace {

cavla::CameraModel camera(const std::string& name, int w, int h, double fovy_deg) {
  cavla::CameraModel c = cavla::CameraModel::from_fovy(name, w, h, fovy_deg);
  c.depth_min_m = 0.01;
  c.depth_max_m = 10.0;
  return c;
}

/// Depth of the plane z_C = d + slope * y_C seen by camera c (a tilted wall).
cavla::Image<float> plane_depth(const cavla::CameraModel& c, double d, double slope = 0.0) {
  cavla::Image<float> depth(c.width, c.height, 1);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const double ry = (v - c.cy) / c.fy;
      depth.at(v, u) = static_cast<float>(d / (1.0 - slope * ry));
    }
  }
  return depth;
}

}  // namespace

TEST(BackProjector, APlaneBackProjectsToItsExactPointsAndReprojectsToItsPixels) {
  const auto c = camera("agentview", 64, 48, 45.0);
  const auto depth = plane_depth(c, 0.8, 0.3);
  cavla::BackProjector p;
  const cavla::PointCloud cloud = p.backproject(depth, c, cavla::CloudFrame::kCamera);
  ASSERT_EQ(cloud.size(), 64 * 48);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const Eigen::Vector3d q = cloud.xyz.col(v * c.width + u).cast<double>();
      EXPECT_NEAR(q.z(), 0.8 + 0.3 * q.y(), 1e-6) << u << "," << v;  // on the plane
      const Eigen::Vector2d px = cavla::project_to_pixel(c, q);
      EXPECT_NEAR(px.x(), u, 1e-6 * 64);  // float points: 1e-6 relative to the image size
      EXPECT_NEAR(px.y(), v, 1e-6 * 48);
    }
  }
}

TEST(BackProjector, UsesEachCamerasOwnIntrinsics) {
  const auto wide = camera("eye_in_hand", 32, 32, 75.0), narrow = camera("agentview", 32, 32, 45.0);
  ASSERT_NE(wide.fx, narrow.fx);
  cavla::BackProjector p;
  const auto a = p.backproject(plane_depth(wide, 1.0), wide, cavla::CloudFrame::kCamera);
  const auto b = p.backproject(plane_depth(narrow, 1.0), narrow, cavla::CloudFrame::kCamera);
  // The corner pixel sees further off-axis through the wide lens: x = (0 - cx) / fx at z = 1.
  EXPECT_NEAR(a.xyz(0, 0), -wide.cx / wide.fx, 1e-6);
  EXPECT_NEAR(b.xyz(0, 0), -narrow.cx / narrow.fx, 1e-6);
  EXPECT_GT(std::abs(a.xyz(0, 0)), 1.5 * std::abs(b.xyz(0, 0)));
}

TEST(BackProjector, ResizedOrCroppedIntrinsicsSeeTheSamePlane) {
  const auto c = camera("agentview", 128, 96, 45.0);
  cavla::BackProjector p;
  for (const cavla::CameraModel& m : {c.resized(64, 48), c.cropped(16, 8, 80, 64)}) {
    const auto cloud = p.backproject(plane_depth(m, 0.5, -0.2), m, cavla::CloudFrame::kCamera);
    for (Eigen::Index i = 0; i < cloud.size(); ++i) EXPECT_NEAR(cloud.xyz(2, i), 0.5 - 0.2 * cloud.xyz(1, i), 1e-6);
  }
}

TEST(BackProjector, DropsAndCountsZeroNanInfiniteNegativeAndOutOfRangeDepth) {
  auto c = camera("agentview", 4, 2, 45.0);
  c.depth_max_m = 2.0;
  cavla::Image<float> depth(4, 2, 1, 1.0f);
  depth.at(0, 0) = 0.0f;
  depth.at(0, 1) = std::numeric_limits<float>::quiet_NaN();
  depth.at(0, 2) = std::numeric_limits<float>::infinity();
  depth.at(0, 3) = -0.5f;
  depth.at(1, 0) = 3.0f;  // beyond depth_max_m
  cavla::BackProjector p;
  cavla::BackprojectStats s;
  const auto cloud = p.backproject(depth, c, cavla::CloudFrame::kCamera, &s);
  EXPECT_EQ(cloud.size(), 3);
  EXPECT_EQ(s.pixels, 8u);
  EXPECT_EQ(s.valid, 3u);
  EXPECT_EQ(s.zero, 1u);
  EXPECT_EQ(s.not_finite, 2u);
  EXPECT_EQ(s.negative, 1u);
  EXPECT_EQ(s.out_of_range, 1u);
  // All invalid: an empty cloud, not an error.
  const auto none = p.backproject(cavla::Image<float>(4, 2, 1, 0.0f), c, cavla::CloudFrame::kCamera);
  EXPECT_TRUE(none.empty());
}

TEST(BackProjector, RefusesAnImageOfAnotherSizeNamingBoth) {
  const auto c = camera("agentview", 128, 128, 45.0);
  cavla::BackProjector p;
  try {
    p.backproject(cavla::Image<float>(64, 64, 1, 1.0f), c, cavla::CloudFrame::kBase);
    FAIL() << "expected a DepthError";
  } catch (const cavla::DepthError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("64x64"), std::string::npos) << m;
    EXPECT_NE(m.find("128x128"), std::string::npos) << m;
    EXPECT_NE(m.find("agentview"), std::string::npos) << m;
  }
  EXPECT_THROW(p.backproject_batch(std::vector<float>(100), 2, c, cavla::CloudFrame::kBase), cavla::DepthError);
}

TEST(BackProjector, PutsPointsInTheBaseFrameThroughXbc) {
  auto c = camera("agentview", 8, 8, 45.0);
  c.X_BC = cavla::look_at(Eigen::Vector3d(1.0, 0.0, 1.0), Eigen::Vector3d(1.0, 0.0, 0.0), Eigen::Vector3d::UnitX());
  cavla::BackProjector p;
  const auto cloud = p.backproject(plane_depth(c, 1.0), c, cavla::CloudFrame::kBase);
  // Looking straight down from 1 m onto z = 0: every point is on the floor.
  for (Eigen::Index i = 0; i < cloud.size(); ++i) EXPECT_NEAR(cloud.xyz(2, i), 0.0, 1e-6);
}

TEST(BackProjector, TheSimulatorsTableSitsAtItsTrueHeightWithinTwoMillimetres) {
  // A frame the MuJoCo bench recorded: the table top is the plane z = 0 of the base frame.
  cavla::EpisodeReader reader(std::string(CAVLA_TEST_DATA_DIR) + "/episodes/bench/pick_soda_can_green.hdf5");
  const cavla::Episode e = reader.read(0);
  const cavla::CameraModel* agentview = nullptr;
  for (const auto& c : reader.info().cameras) agentview = c.name == "agentview" ? &c : agentview;
  ASSERT_NE(agentview, nullptr);
  const auto& d = e.depth.at("agentview");
  const auto& seg = e.segmentation.at("agentview");
  const std::size_t H = d.shape[1], W = d.shape[2];
  cavla::Image<float> depth(static_cast<int>(W), static_cast<int>(H), 1);
  std::copy(d.data.begin(), d.data.begin() + static_cast<long>(H * W), depth.data.begin());
  // The table is the segment that fills the bottom row of the image.
  const int table = seg.data[(H - 1) * W + W / 2];
  // Keep every pixel (the floor beyond the table lies past the camera's 3 m range), so that
  // cloud columns are pixels.
  cavla::CameraModel keep_all = *agentview;
  keep_all.depth_max_m = 100.0;
  cavla::BackProjector p;
  const auto cloud = p.backproject(depth, keep_all, cavla::CloudFrame::kBase);
  ASSERT_EQ(static_cast<std::size_t>(cloud.size()), H * W);
  int table_pixels = 0, within = 0;
  for (std::size_t i = 0; i < H * W; ++i) {
    if (seg.data[i] != table) continue;
    ++table_pixels;
    within += std::abs(cloud.xyz(2, static_cast<Eigen::Index>(i))) <= 0.002f;
  }
  EXPECT_GT(table_pixels, static_cast<int>(H * W / 4));
  EXPECT_EQ(within, table_pixels);
}
