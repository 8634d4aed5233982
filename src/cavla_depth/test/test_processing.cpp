#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_depth/io.hpp>
#include <cavla_depth/processing.hpp>
#include <filesystem>
#include <fstream>
#include <random>

namespace {

/// A 40 x 40 cm table at z = 0 sampled every 5 mm, with a 6 cm cube standing on it and a few
/// far outliers.
cavla::PointCloud tabletop(bool colour = false) {
  std::vector<Eigen::Vector3f> p;
  for (float x = 0.3f; x < 0.7f; x += 0.005f) {
    for (float y = -0.2f; y < 0.2f; y += 0.005f) p.emplace_back(x, y, 0.0f);
  }
  for (float x = 0.47f; x <= 0.53f; x += 0.005f) {
    for (float y = -0.03f; y <= 0.03f; y += 0.005f) p.emplace_back(x, y, 0.06f);
  }
  for (int k = 0; k < 5; ++k) p.emplace_back(0.5f, 0.0f, 0.3f + 0.1f * k);
  cavla::PointCloud c;
  c.xyz.resize(3, static_cast<Eigen::Index>(p.size()));
  for (std::size_t i = 0; i < p.size(); ++i) c.xyz.col(static_cast<Eigen::Index>(i)) = p[i];
  if (colour) c.rgb = Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic>::Constant(3, c.size(), 200);
  return c;
}

double min_pairwise_distance(const Eigen::Matrix3Xf& xyz) {
  double best = 1e9;
  for (Eigen::Index i = 0; i < xyz.cols(); ++i) {
    for (Eigen::Index j = i + 1; j < xyz.cols(); ++j) best = std::min(best, double((xyz.col(i) - xyz.col(j)).norm()));
  }
  return best;
}

}  // namespace

TEST(FilterCloud, EachFilterRunsOnlyWhenSwitchedOn) {
  const cavla::PointCloud in = tabletop();
  cavla::FilterStats s;
  EXPECT_EQ(cavla::filter_cloud(in, {}, &s).size(), in.size());
  EXPECT_FALSE(s.plane.has_value());

  cavla::FilterConfig crop;
  crop.crop_min_m = Eigen::Vector3f(0.3f, -0.2f, -0.01f);
  crop.crop_max_m = Eigen::Vector3f(0.7f, 0.2f, 0.2f);
  EXPECT_EQ(cavla::filter_cloud(in, crop).size(), in.size() - 5);  // the far points are outside

  cavla::FilterConfig voxel;
  voxel.voxel_m = 0.02f;
  EXPECT_LT(cavla::filter_cloud(in, voxel).size(), in.size() / 10);

  cavla::FilterConfig outliers;
  outliers.outlier_k = 8;
  const auto kept = cavla::filter_cloud(in, outliers);
  EXPECT_LE(kept.size(), in.size() - 5);
  EXPECT_LT(kept.xyz.row(2).maxCoeff(), 0.1f);  // the stray points above the table are gone

  cavla::FilterConfig plane;
  plane.plane_distance_m = 0.005f;
  const auto objects = cavla::filter_cloud(in, plane, &s);
  ASSERT_TRUE(s.plane.has_value());
  EXPECT_NEAR(std::abs((*s.plane)(2)), 1.0f, 1e-3f);  // the table's normal is z
  EXPECT_EQ(objects.size(), 13 * 13 + 5);             // the cube's top and the stray points remain
}

TEST(SamplePoints, FarthestPointSamplingIsSeededAndSpreadsBetterThanRandom) {
  const cavla::PointCloud in = tabletop();
  const auto a = cavla::sample_points(in, 256, cavla::SamplingMethod::kFarthestPoint, 3);
  const auto b = cavla::sample_points(in, 256, cavla::SamplingMethod::kFarthestPoint, 3);
  const auto r = cavla::sample_points(in, 256, cavla::SamplingMethod::kRandom, 3);
  EXPECT_EQ(a.xyz, b.xyz);
  EXPECT_EQ(a.xyz.cols(), 256);
  EXPECT_TRUE(a.has_depth);
  EXPECT_EQ(a.distinct_points, 256);
  EXPECT_GT(min_pairwise_distance(a.xyz), 2.0 * min_pairwise_distance(r.xyz));
  EXPECT_NE(cavla::sample_points(in, 256, cavla::SamplingMethod::kRandom, 4).xyz, r.xyz);
}

TEST(SamplePoints, RepeatsTooFewPointsAndFlagsAnEmptyCloud) {
  cavla::PointCloud three;
  three.xyz.resize(3, 3);
  three.xyz << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  const auto s = cavla::sample_points(three, 8, cavla::SamplingMethod::kFarthestPoint, 0);
  EXPECT_EQ(s.xyz.cols(), 8);
  EXPECT_EQ(s.distinct_points, 3);
  EXPECT_TRUE(s.has_depth);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(s.xyz.col(k), three.xyz.col(k % 3));
  const auto none = cavla::sample_points(cavla::PointCloud{}, 8, cavla::SamplingMethod::kRandom, 0);
  EXPECT_FALSE(none.has_depth);
  EXPECT_EQ(none.distinct_points, 0);
  EXPECT_TRUE(none.xyz.isZero());
  EXPECT_THROW(cavla::sample_points(three, 0, cavla::SamplingMethod::kRandom, 0), cavla::DepthError);
}

TEST(CloudFiles, PcdAndPlyRoundTripWithAndWithoutColour) {
  for (bool colour : {false, true}) {
    const cavla::PointCloud in = tabletop(colour);
    for (const char* ext : {".pcd", ".ply"}) {
      const std::string path =
          (std::filesystem::path(::testing::TempDir()) / (std::string("cloud") + (colour ? "_rgb" : "") + ext))
              .string();
      cavla::write_cloud(path, in);
      const cavla::PointCloud back = cavla::read_cloud(path);
      ASSERT_EQ(back.size(), in.size()) << path;
      EXPECT_TRUE(back.xyz.isApprox(in.xyz, 1e-6f)) << path;
      EXPECT_EQ(back.has_colour(), colour) << path;
      if (colour) {
        EXPECT_EQ(back.rgb, in.rgb) << path;
      }
    }
  }
  EXPECT_THROW(cavla::write_cloud("cloud.xyz", tabletop()), cavla::DepthError);
}

TEST(DepthConfig, LoadsTheDefaultAndRejectsUnknownKeys) {
  const auto c = cavla::DepthConfig::load(std::string(CAVLA_CONFIG_DIR) + "/depth/default.yaml");
  EXPECT_EQ(c.num_points, 1024);
  EXPECT_EQ(c.sampling, cavla::SamplingMethod::kFarthestPoint);
  EXPECT_TRUE(c.filter.crop_min_m.has_value());
  EXPECT_TRUE(c.filter.voxel_m.has_value());
  EXPECT_FALSE(c.filter.plane_distance_m.has_value());
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "depth_bad.yaml").string();
  std::ofstream(path) << "sampling:\n  num_points: 1024\n  method: farthest_point\n  colour_mode: rgb\n";
  try {
    cavla::DepthConfig::load(path);
    FAIL() << "expected a ConfigError";
  } catch (const cavla::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("colour_mode"), std::string::npos) << e.what();
  }
}
