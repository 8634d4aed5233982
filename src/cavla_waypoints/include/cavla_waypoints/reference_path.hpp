#pragma once
/// @file reference_path.hpp
/// A smooth, seeded end-effector path for tests, benchmarks and examples: what a policy's
/// consecutive chunks look like when they agree with each other. Position and yaw follow
/// p(t) = p0 + A (1 - cos(w t)) per axis, which starts at rest in velocity.

#include <Eigen/Geometry>
#include <cavla_common/types.hpp>
#include <cstdint>

namespace cavla {

struct ReferencePath {
  Eigen::Isometry3d X_BE0 = Eigen::Isometry3d::Identity();  ///< pose at t = 0
  Eigen::Vector3d amplitude_m = Eigen::Vector3d::Zero();    ///< per axis
  Eigen::Vector3d omega_rad_s = Eigen::Vector3d::Ones();    ///< per axis
  double yaw_amplitude_rad = 0.0;
  double yaw_omega_rad_s = 1.0;

  /// A seeded random path from X_BE0 with amplitudes up to `max_amplitude_m` and angular
  /// frequencies in [1, 2.5] rad/s: peak TCP speeds up to about 0.35 m/s and accelerations up to
  /// about 0.9 m/s^2 per axis, the range of tabletop demonstrations.
  static ReferencePath random(const Eigen::Isometry3d& X_BE0, std::uint64_t seed, double max_amplitude_m = 0.08);

  Eigen::Isometry3d pose(double t_s) const;
  /// K waypoints at times t0 + period * (1..K), time_from_start relative to t0.
  ActionChunk chunk(double t0_s, int K = 8, double period_s = 0.05, double gripper = 0.0) const;
};

/// K waypoints `period_s` apart from X_BE0 along a minimum-jerk profile (rest to rest) to X_BE0
/// moved by dp_m and turned by yaw_rad about the base z axis.
ActionChunk min_jerk_chunk(const Eigen::Isometry3d& X_BE0, const Eigen::Vector3d& dp_m, int K = 8, double yaw_rad = 0.0,
                           double period_s = 0.05);

}  // namespace cavla
