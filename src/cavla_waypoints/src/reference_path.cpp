#include "cavla_waypoints/reference_path.hpp"

#include <cmath>
#include <random>

namespace cavla {

ReferencePath ReferencePath::random(const Eigen::Isometry3d& X_BE0, std::uint64_t seed, double max_amplitude_m) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> a(-max_amplitude_m, max_amplitude_m), w(1.0, 2.5), yaw(-0.3, 0.3);
  ReferencePath p;
  p.X_BE0 = X_BE0;
  p.amplitude_m = Eigen::Vector3d(a(rng), a(rng), a(rng));
  p.omega_rad_s = Eigen::Vector3d(w(rng), w(rng), w(rng));
  p.yaw_amplitude_rad = yaw(rng);
  p.yaw_omega_rad_s = w(rng);
  return p;
}

Eigen::Isometry3d ReferencePath::pose(double t) const {
  Eigen::Isometry3d X = X_BE0;
  for (int i = 0; i < 3; ++i) X.translation()(i) += amplitude_m(i) * (1.0 - std::cos(omega_rad_s(i) * t));
  const double yaw = yaw_amplitude_rad * (1.0 - std::cos(yaw_omega_rad_s * t));
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * X_BE0.linear();
  return X;
}

ActionChunk ReferencePath::chunk(double t0, int K, double period, double gripper) const {
  ActionChunk c;
  c.period_s = period;
  for (int k = 1; k <= K; ++k) {
    Waypoint w;
    w.time_from_start_s = period * k;
    w.X_BE = pose(t0 + period * k);
    w.gripper = gripper;
    c.waypoints.push_back(w);
  }
  return c;
}

ActionChunk min_jerk_chunk(const Eigen::Isometry3d& X_BE0, const Eigen::Vector3d& dp_m, int K, double yaw_rad,
                           double period_s) {
  ActionChunk chunk;
  chunk.period_s = period_s;
  for (int k = 1; k <= K; ++k) {
    const double s = static_cast<double>(k) / K, h = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    Waypoint w;
    w.time_from_start_s = period_s * k;
    w.X_BE = X_BE0;
    w.X_BE.translation() += h * dp_m;
    w.X_BE.linear() = Eigen::AngleAxisd(h * yaw_rad, Eigen::Vector3d::UnitZ()) * X_BE0.linear();
    chunk.waypoints.push_back(w);
  }
  return chunk;
}

}  // namespace cavla
