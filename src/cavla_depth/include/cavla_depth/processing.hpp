#pragma once
/// @file processing.hpp
/// From a back-projected cloud to the N points the encoder reads: PCL filtering (crop box,
/// voxel grid, statistical outlier removal, table-plane removal by RANSAC; each optional) and
/// seeded sampling (farthest-point or random), with a documented answer when too few points
/// remain.
///
/// @code
///   const auto config = cavla::DepthConfig::load("configs/depth/default.yaml");
///   cavla::DepthBranch branch(config);
///   const cavla::SampledCloud s = branch.process(frame, camera);   // s.xyz is 3 x N
/// @endcode

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>

#include "cavla_depth/point_cloud.hpp"

namespace cavla {

class ConfigNode;

struct FilterConfig {
  // Workspace crop box in the cloud's frame (m); off when empty.
  std::optional<Eigen::Vector3f> crop_min_m, crop_max_m;
  // Voxel grid: one point per voxel (the centroid); off when empty.
  std::optional<float> voxel_m;
  // Statistical outlier removal: drop points whose mean distance to their k neighbours is
  // more than `outlier_std` standard deviations above the mean; off when outlier_k is empty.
  std::optional<int> outlier_k;
  float outlier_std = 2.0f;
  // Table-plane removal by RANSAC: the largest plane within `plane_distance_m`; off when empty.
  std::optional<float> plane_distance_m;
  int plane_iterations = 100;
};

struct FilterStats {
  std::size_t input = 0, after_crop = 0, after_voxel = 0, after_outliers = 0, after_plane = 0;
  /// The removed plane, when plane removal ran and found one: a x + b y + c z + d = 0.
  std::optional<Eigen::Vector4f> plane;
};

/// Runs the enabled filters in the order of FilterConfig. Colour is kept when present (the
/// voxel grid averages it).
PointCloud filter_cloud(const PointCloud& cloud, const FilterConfig& config, FilterStats* stats = nullptr);

enum class SamplingMethod { kFarthestPoint, kRandom };
const char* to_string(SamplingMethod m);

/// The encoder's input: exactly N points.
struct SampledCloud {
  Eigen::Matrix3Xf xyz;                                ///< 3 x N, m
  Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic> rgb;  ///< 3 x N when colour was carried
  /// Distinct input points behind the N columns. When fewer than N were available, the
  /// sample repeats them cyclically (a max-pooled encoder is unchanged by repeats); when none
  /// were, `xyz` is all zeros and `has_depth` is false: the policy then uses its learned
  /// "no depth" token instead of the encoder's output.
  Eigen::Index distinct_points = 0;
  bool has_depth = false;
};

/// Seeded sampling to `n` points (the same seed gives the same sample). Farthest-point
/// sampling starts from a seeded random point. Throws DepthError when n < 1.
SampledCloud sample_points(const PointCloud& cloud, int n, SamplingMethod method, std::uint64_t seed);

/// Everything the depth branch is configured with (configs/depth/*.yaml).
struct DepthConfig {
  FilterConfig filter;
  int num_points = 1024;
  SamplingMethod sampling = SamplingMethod::kFarthestPoint;
  bool colour = false;  ///< carry xyz + rgb
  std::uint64_t seed = 0;

  /// Loads and validates a config (every key checked). Throws ConfigError.
  static DepthConfig load(const std::string& path);
  /// The same from YAML text (a checkpoint's depth.yaml); `source` names it in errors.
  static DepthConfig parse(const std::string& yaml, const std::string& source);
  /// The same from a parsed node.
  static DepthConfig from_config(const ConfigNode& root);
};

/// Wall time of each step of DepthBranch::process, in milliseconds.
struct BranchTimes {
  double backproject_ms = 0.0;
  double filter_ms = 0.0;
  double sample_ms = 0.0;
};

/// Back-projection, filtering and sampling of one camera frame, in the base frame.
class DepthBranch {
 public:
  explicit DepthBranch(DepthConfig config);
  /// The optional outputs report what each step dropped and how long it took.
  SampledCloud process(const RgbdFrame& frame, const CameraModel& camera, BackprojectStats* bp = nullptr,
                       FilterStats* filtered = nullptr, BranchTimes* times = nullptr);
  const DepthConfig& config() const { return config_; }

 private:
  DepthConfig config_;
  BackProjector projector_;
};

}  // namespace cavla
