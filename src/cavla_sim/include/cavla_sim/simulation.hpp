#pragma once
/// @file simulation.hpp
/// The bench's physics: a Scene in MuJoCo at a 2 ms step, with the arm's controller interface.
///
/// The controller offers the contract of a ros2_control joint-trajectory controller: it takes a
/// Trajectory (positions, velocities, accelerations with time_from_start), interpolates it
/// quintically at the physics rate, replaces the running one from the current time, and holds
/// the posture when it has nothing to do. A trajectory that is not finite, names other joints,
/// leaves the limits or starts away from the arm is refused, and the arm holds.
///
/// @code
///   cavla::Simulation sim(scene, robot, robot.rest_posture());
///   if (!sim.command_trajectory(trajectory).ok()) { /* refused: the arm holds */ }
///   sim.advance(trajectory.duration_s());
///   const cavla::GoalReport goals = sim.evaluate_goals(task);
/// @endcode

#include <Eigen/Geometry>
#include <cavla_common/task.hpp>
#include <cavla_common/types.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_sim/scene.hpp"

namespace cavla {

enum class CommandStatus {
  kAccepted,
  kRefused,  ///< not executed; `message` says why; the arm holds
};
const char* to_string(CommandStatus s);

struct CommandResult {
  CommandStatus status = CommandStatus::kAccepted;
  std::string message;
  bool ok() const { return status == CommandStatus::kAccepted; }
};

struct SimulationOptions {
  bool rendering = true;  ///< create an EGL context (off: physics only)
  int max_render_width = 512;
  int max_render_height = 512;
  // Computed-torque tracking gains, per unit of joint inertia (critically damped at 50 rad/s).
  double kp_1_s2 = 2500.0;
  double kd_1_s = 100.0;
  double gripper_speed_m_s = 0.1;         ///< finger speed of the gripper's position ramp
  double max_start_deviation_rad = 0.05;  ///< a trajectory must start this close to the measured joints
  double limit_tolerance = 1.05;          ///< velocity limits are checked with this margin
};

/// Truth value of one goal atom.
struct PredicateValue {
  std::string atom;  ///< e.g. "(On soda_can_1 green_area_1)"
  bool holds = false;
};

struct GoalReport {
  std::vector<PredicateValue> predicates;
  bool objects_at_rest = false;  ///< goal objects still and not touched by the fingers
  bool success = false;          ///< every predicate holds and objects_at_rest
};

class Simulation {
 public:
  /// Compiles the scene (it must have an arm) and puts the arm at `q_initial`, fingers open.
  /// Throws SimError when MuJoCo rejects the model or the scene's joints are not the robot's.
  Simulation(const Scene& scene, const RobotModel& robot, const Eigen::VectorXd& q_initial,
             const SimulationOptions& options = {});
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  // --- Time.
  double time_s() const;
  double timestep_s() const;
  void step(int steps = 1);
  /// Steps for `duration_s`, rounded to whole physics steps.
  void advance(double duration_s);

  // --- The arm's controller.
  /// Starts `trajectory` now (its t = 0 is the current time), replacing any running one.
  CommandResult command_trajectory(const Trajectory& trajectory);
  /// Sets the gripper's target width (m, 0 = closed, squeezing with the fingers' force limit).
  /// Overrides the running trajectory's gripper channel until the next trajectory.
  CommandResult command_gripper(double width_m);
  /// Stops the running trajectory and holds the current posture.
  void hold();
  /// An external controller's setpoint (rad, rad/s, rad/s^2), tracked until the next one: the
  /// path for a controller that interpolates itself (cavla_bridge's ControllerEndpoint). Replaces
  /// a running trajectory. Throws SimError on a size mismatch or a non-finite value.
  void command_setpoint(const Eigen::VectorXd& q, const Eigen::VectorXd& dq, const Eigen::VectorXd& ddq);
  /// Whether a trajectory is running (not yet at its last sample).
  bool trajectory_active() const;
  /// The gripper's target width now (m).
  double gripper_target_m() const;
  /// Joint reference of the controller now (rad).
  Eigen::VectorXd reference_q() const;

  // --- State.
  RobotState robot_state() const;
  /// Finger positions (m), LIBERO's gripper_states.
  Eigen::Vector2d finger_positions_m() const;
  const Scene& scene() const;
  const RobotModel& robot() const;
  /// The object's body frame (its base centre) in the base frame. Throws SimError on an
  /// unknown name.
  Eigen::Isometry3d object_pose(const std::string& name) const;
  /// [angular; linear] velocity of an object in the base frame.
  Vector6d object_velocity(const std::string& name) const;
  /// Whether any finger pad or finger touches the object.
  bool gripper_touches(const std::string& name) const;
  /// Goal predicates of `task` (On, In) evaluated on the physics state.
  GoalReport evaluate_goals(const TaskSpec& task) const;
  /// qpos, qvel, ctrl and time: the whole physics state, for determinism checks.
  std::vector<double> physics_state() const;

  // --- Cameras (need options.rendering).
  RgbdFrame render(const std::string& camera, int width, int height);
  CameraModel camera_model(const std::string& camera, int width, int height) const;
  /// "egl-surfaceless" or "egl-device".
  const std::string& render_backend() const;
  /// Body names by segmentation id.
  const std::vector<std::string>& segment_names() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
