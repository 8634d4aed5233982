#pragma once
// Shared fixtures for cavla_waypoints tests: the Panda model and chunk builders.
#include <cavla_waypoints/reference_path.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <string>

namespace cavla::test {

inline const RobotModel& panda() {
  static const RobotModel robot = RobotModel::load(std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml");
  return robot;
}

using cavla::min_jerk_chunk;

inline SmoothingStart at_rest(const Eigen::VectorXd& q) {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(q.size());
  return SmoothingRequest::joint_state(q, zero, zero);
}

}  // namespace cavla::test
