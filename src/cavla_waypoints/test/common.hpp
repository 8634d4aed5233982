#pragma once
// Shared fixtures for cavla_waypoints tests: the Panda model and chunk builders.
#include <cavla_waypoints/robot_model.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <string>

namespace cavla::test {

inline const RobotModel& panda() {
  static const RobotModel robot = RobotModel::load(std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml");
  return robot;
}

/// K waypoints at 20 Hz from X0 along a minimum-jerk profile toward X0 shifted by dp_m.
inline ActionChunk min_jerk_chunk(const Eigen::Isometry3d& X0, const Eigen::Vector3d& dp_m, int K = 8,
                                  double yaw_rad = 0.0) {
  ActionChunk chunk;
  for (int k = 1; k <= K; ++k) {
    const double s = static_cast<double>(k) / K, h = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    Waypoint w;
    w.time_from_start_s = 0.05 * k;
    w.X_BE = X0;
    w.X_BE.translation() += h * dp_m;
    w.X_BE.linear() = Eigen::AngleAxisd(h * yaw_rad, Eigen::Vector3d::UnitZ()) * X0.linear();
    chunk.waypoints.push_back(w);
  }
  return chunk;
}

inline SmoothingStart at_rest(const Eigen::VectorXd& q) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(q.size());
  return SmoothingRequest::joint_state(q, zero, zero);
}

}  // namespace cavla::test
