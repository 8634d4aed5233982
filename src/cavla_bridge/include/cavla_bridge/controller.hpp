#pragma once
/// @file controller.hpp
/// The controller side of the link: what a robot (or the bench) runs to take the policy's
/// trajectories. It validates every message, interpolates quintically at its own rate, and
/// decelerates to rest within the limits and holds when the trajectory ends or updates go stale.
///
/// @code
///   cavla::ControllerOptions options;                    // joint names and limits of the arm
///   options.joint_names = robot.joint_names();
///   options.q_min_rad = limits.position_min_rad;  // ... q_max, dq_max, ddq_max
///   cavla::ControllerEndpoint controller(participant, options, q_start);
///   for (;;) {                                           // at options.rate_hz
///     const cavla::Setpoint s = controller.update(now_s, q_measured);
///     send_to_robot(s.q, s.dq, s.ddq);
///     controller.publish_state(measured_state);          // rt/joint_states
///   }
/// @endcode

#include <Eigen/Core>
#include <cavla_common/types.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_bridge/participant.hpp"

namespace cavla {

struct ControllerOptions {
  // Robot.
  std::vector<std::string> joint_names;
  /// Published after the arm's joints in joint_states, each at half the gripper width, as
  /// franka_ros2's joint_state_broadcaster does (e.g. panda_finger_joint1, panda_finger_joint2);
  /// empty: the state has the arm's joints only.
  std::vector<std::string> finger_joint_names;
  Eigen::VectorXd q_min_rad, q_max_rad;  ///< position limits
  Eigen::VectorXd dq_max_rad_s;          ///< velocity limits
  Eigen::VectorXd ddq_max_rad_s2;        ///< acceleration limits

  // Timing.
  double rate_hz = 1000.0;  ///< the interpolation rate (the caller's loop)
  /// Input is stale when no trajectory arrived for this long while one is executing (s).
  double deadline_s = 0.1;

  // Input bounds.
  std::size_t max_points = 10000;  ///< longer trajectories are refused, not truncated
  /// A trajectory's first point may not be further than this from the current setpoint (rad).
  double start_tolerance_rad = 0.1;

  void validate() const;  ///< throws BridgeError naming the field
};

/// What the controller is doing.
enum class ControllerMode {
  kIdle,      ///< no trajectory yet: holding the initial position
  kTracking,  ///< following a trajectory
  kStopping,  ///< decelerating to rest (the trajectory ended moving, or input went stale)
  kHolding,   ///< at rest, holding
};
const char* to_string(ControllerMode m);

struct Setpoint {
  Eigen::VectorXd q, dq, ddq;  ///< rad, rad/s, rad/s^2
  ControllerMode mode = ControllerMode::kIdle;
};

/// A logged event: a refusal, a stale input, a stop or a hold.
struct ControllerEvent {
  double t_s = 0.0;   ///< controller time of the event
  std::string what;   ///< "refused", "stale", "stopping", "holding", "accepted"
  std::string cause;  ///< e.g. "point 3: position of panda_joint2 is NaN"
};

/// Checks a trajectory as the controller would (names, NaN, time order, limits, size); the
/// reason of the first problem, or nullopt when it is acceptable.
std::optional<std::string> check_joint_trajectory(const std::vector<std::string>& joint_names,
                                                  const std::vector<JointTrajectoryPoint>& points,
                                                  const ControllerOptions& options);

class ControllerEndpoint {
 public:
  /// Subscribes to the joint trajectory and gripper topics and publishes joint states.
  /// `initial_q` is the position held until the first trajectory.
  ControllerEndpoint(Participant& participant, ControllerOptions options, const Eigen::VectorXd& initial_q,
                     const Topics& topics = {});
  ~ControllerEndpoint();

  /// Advances to controller time `now_s` (s, monotonic) and returns the setpoint to send.
  Setpoint update(double now_s);
  /// Publishes the measured state on joint_states: the arm's joints, then the fingers (each
  /// at half of state.gripper_width_m) when the options name them.
  void publish_state(const RobotState& state);

  ControllerMode mode() const;
  /// The latest accepted gripper command (opening, m), if any.
  std::optional<double> gripper_width_m() const;
  std::vector<ControllerEvent> events() const;  ///< every event so far
  std::size_t accepted() const;                 ///< trajectories accepted
  std::size_t refused() const;                  ///< trajectories refused

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
