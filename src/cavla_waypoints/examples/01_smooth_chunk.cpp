// 01: smooth one 8-waypoint chunk from the Panda's rest posture and validate the result.
#include <cavla_waypoints/reference_path.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <cavla_waypoints/validator.hpp>
#include <cstdlib>
#include <iostream>

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 1;  // e.g. 50 to see the steady-state time
  const auto robot = cavla::RobotModel::load(std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml");
  const Eigen::VectorXd q0 = robot.rest_posture();
  const Eigen::Isometry3d X0 = robot.forward_kinematics(q0);

  // Eight waypoints at 20 Hz: 6 cm forward and 4 cm down from rest to rest along a
  // minimum-jerk profile, closing the gripper for the last two.
  cavla::ActionChunk chunk = cavla::min_jerk_chunk(X0, Eigen::Vector3d(0.06, 0.0, -0.04));
  for (size_t k = 6; k < chunk.waypoints.size(); ++k) chunk.waypoints[k].gripper = 1.0;
  cavla::SmoothingRequest request;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(robot.num_joints());
  request.current = cavla::SmoothingRequest::joint_state(q0, zero, zero);
  request.chunk = chunk;
  request.options.final_chunk = true;

  const cavla::WaypointSmoother smoother(robot);
  cavla::SmoothingResult result = smoother.smooth(request);
  for (int i = 1; i < repeats; ++i) result = smoother.smooth(request);
  std::cout << "status " << cavla::to_string(result.status) << ", " << result.trajectory.samples.size() << " samples, "
            << result.iterations << " Ipopt iterations, " << result.solve_time_ms << " ms\n"
            << "max tracking error " << result.max_position_error_m * 1e3 << " mm, "
            << result.max_rotation_error_rad * 180.0 / 3.14159265358979 << " deg\n";
  const auto check = cavla::validate_trajectory(result.trajectory, robot.limits(), cavla::JointStart{q0, zero, zero});
  std::cout << "validator: " << check.message() << "\n";
  return result.ok() && check.valid ? 0 : 1;
}
