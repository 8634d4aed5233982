#pragma once
/// @file smoother.hpp
/// WaypointSmoother: an action chunk of SE(3) waypoints in, a dense trajectory continuous in
/// position, velocity and acceleration out, within the robot's limits, solved with Ipopt.
///
/// @code
///   cavla::WaypointSmoother smoother(robot);                 // robot: cavla::RobotModel
///   cavla::SmoothingRequest request;
///   request.current = cavla::SmoothingRequest::joint_state(q, dq, ddq);
///   request.chunk = chunk;                                    // cavla::ActionChunk
///   const cavla::SmoothingResult result = smoother.smooth(request);
///   if (result.ok()) publish(result.trajectory);
///   // next chunk, joined continuously: start from result.spline.evaluate(handoff_s)
/// @endcode
///
/// Joint mode (the default): decision variables are the control points of a cubic B-spline in
/// joint space (see bspline.hpp). The objective is the integral of squared jerk, normalized by
/// the jerk limits, plus weighted tracking of every waypoint through forward kinematics
/// (position error and the log map of the rotation error). Joint limits are linear bounds on
/// control points. The three leading control points are fixed by the current (q, dq, ddq), so
/// consecutive chunks join exactly. A final chunk ends at rest.
///
/// Cartesian mode: the same spline in 6 coordinates, TCP position and rotation vector relative
/// to a reference orientation (by default the current one), so that no rotation crosses the
/// branch cut at pi. Cartesian limits bound each axis by limit / sqrt(3), which bounds the norm.
///
/// When the limits cannot be met on the policy's timing, time is stretched (x1.25, 1.5, 2, 3, 4,
/// then by x1.5 up to max_time_scale; attempts below the stretch that the unconstrained solution
/// needs are skipped) and the result is SlowedDown with the factor reported. Gripper events keep their (scaled)
/// times: the gripper command at t is that of the last waypoint at or before t.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cavla_common/types.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_waypoints/bspline.hpp"
#include "cavla_waypoints/robot_model.hpp"

namespace cavla {

enum class SmoothingMode { kJoint, kCartesian };
const char* to_string(SmoothingMode m);
/// "joint" or "cartesian"; throws WaypointsError otherwise.
SmoothingMode smoothing_mode_from_string(const std::string& s);

enum class SmoothingStatus {
  kSolved,      ///< on the requested timing, within limits
  kSlowedDown,  ///< within limits after stretching time by `time_scale`
  kInfeasible,  ///< no timing up to the largest stretch meets the limits; `message` says why
  kFailed,      ///< the solver failed (numerical trouble, iteration limit); `message` says why
  kTimedOut,    ///< SmoothingOptions::time_budget_s ran out before an acceptable solution
};
const char* to_string(SmoothingStatus s);

struct SmoothingOptions {
  SmoothingMode mode = SmoothingMode::kJoint;
  double output_period_s = 0.001;  ///< dense sample period (1 kHz controllers)
  int knots_per_waypoint = 1;      ///< knot spacing = chunk period / this
  bool final_chunk = false;        ///< end at rest (zero velocity and acceleration)
  // Objective weights.
  double jerk_weight = 100.0;             ///< on (jerk / jerk limit)^2 integrated over time; the limits
                                          ///< are far above comfortable jerk, hence the weight
  double velocity_weight = 1e-3;          ///< on (velocity / velocity limit)^2, integrated
  double posture_weight_per_rad2 = 1.0;   ///< joint mode: toward the IK / warm-start posture
  double position_weight_per_m2 = 1e6;    ///< on squared waypoint position error
  double rotation_weight_per_rad2 = 1e4;  ///< on squared waypoint rotation error
  double joint_weight_per_rad2 = 1e6;     ///< on squared joint-target error (joint_targets)
  // Cartesian mode only: angular limits of the TCP (Franka's published values).
  double angular_speed_rad_s = 2.5;
  double angular_acceleration_rad_s2 = 25.0;
  double angular_jerk_rad_s3 = 12500.0;
  // Solver.
  int max_iterations = 200;
  double tolerance = 1e-6;
  /// Ipopt's monotone barrier from mu = 1e-3 instead of its adaptive one: fewer, steadier
  /// iterations on the loop's quadratic problems (joint targets, warm start); `cavla bench
  /// pipeline` measured smoothing p99 20 ms against 27 ms. Slightly slower on replays. It
  /// applies to warm starts: a convex QP (joint targets) without one is always solved with
  /// Mehrotra's predictor-corrector, which needs fewer iterations from scratch.
  bool monotone_barrier = false;
  double max_time_scale = 4.0;  ///< largest stretch tried before Infeasible
  /// Joint mode: the trajectory after its fixed start stays this far inside the position limits
  /// (rad), so that tracking error does not carry the arm past a limit it is pressed against
  /// (every later trajectory would then start past it and fail validation). 0: the limits.
  double position_margin_rad = 0.0;
  /// Wall time for the whole request, every attempt included (s); none: no limit. Over it the
  /// result is TimedOut: a loop that replans every period cannot wait.
  std::optional<double> time_budget_s;
  // Acceptance: a solution farther than this from any waypoint is slowed down, then refused.
  // A replayed demonstration is met within the defaults; a closed loop that replans every step
  // can accept more, since the next chunk corrects it.
  double max_waypoint_error_m = 0.002;
  double max_waypoint_error_rad = 0.0175;
};

/// Start state in the mode's coordinates: joint positions (rad) in joint mode; in Cartesian
/// mode [p (m); r (rad)], r the rotation vector of the orientation relative to `reference`.
struct SmoothingStart {
  Eigen::VectorXd position;
  Eigen::VectorXd velocity;
  Eigen::VectorXd acceleration;
  Eigen::Quaterniond reference = Eigen::Quaterniond::Identity();  ///< Cartesian mode only
  double gripper = 0.0;                                           ///< gripper command before the first waypoint
};

struct SmoothingRequest {
  // Current state.
  SmoothingStart current;
  // Target.
  ActionChunk chunk;
  // Options (limits come from the RobotModel).
  SmoothingOptions options;
  /// Joint mode only, optional: track these configurations (one per waypoint) instead of the
  /// waypoint poses, e.g. a collision-free path from the planner. Waypoint poses still serve
  /// the tracking-error report and the gripper.
  std::vector<Eigen::VectorXd> joint_targets;
  /// Warm start: a previous solution, read from `offset_s` on (the hand-off time).
  std::optional<CubicBSpline> warm_start;
  double warm_start_offset_s = 0.0;

  static SmoothingStart joint_state(const Eigen::VectorXd& q, const Eigen::VectorXd& dq, const Eigen::VectorXd& ddq,
                                    double gripper = 0.0);
  /// A Cartesian start at pose X_BE with twist V_BE ([angular; linear], base frame) and zero
  /// acceleration; the reference is the current orientation, so r = 0.
  static SmoothingStart cartesian_state(const Eigen::Isometry3d& X_BE, const Vector6d& V_BE, double gripper = 0.0);
};

struct SmoothingResult {
  SmoothingStatus status = SmoothingStatus::kFailed;
  std::string message;    ///< reason for Infeasible / Failed, empty otherwise
  Trajectory trajectory;  ///< dense samples (empty unless ok())
  /// The solution, for hand-off and warm start. After kTimedOut, Ipopt's iterate when it was
  /// stopped (no control points if it never ran): a warm start for trying again.
  CubicBSpline spline;
  SmoothingMode mode = SmoothingMode::kJoint;
  Eigen::Quaterniond reference = Eigen::Quaterniond::Identity();  ///< Cartesian mode
  double time_scale = 1.0;                                        ///< > 1 when slowed down
  double max_position_error_m = 0.0;                              ///< at the (scaled) waypoint times
  double max_rotation_error_rad = 0.0;
  int iterations = 0;  ///< Ipopt iterations summed over attempts
  double solve_time_ms = 0.0;

  bool ok() const { return status == SmoothingStatus::kSolved || status == SmoothingStatus::kSlowedDown; }
  /// The start state for a chunk handed off at time t_s of this solution (exact).
  SmoothingStart state_at(double t_s, double gripper) const;
};

class WaypointSmoother {
 public:
  explicit WaypointSmoother(RobotModel robot);
  ~WaypointSmoother();
  WaypointSmoother(WaypointSmoother&&) noexcept;
  WaypointSmoother& operator=(WaypointSmoother&&) noexcept;

  /// Not thread-safe (the Ipopt application is reused): use one smoother per thread.
  /// Throws WaypointsError on bad input: an empty chunk, a NaN or infinite waypoint or state,
  /// non-increasing times, a start state of the wrong size. Infeasibility is a status.
  SmoothingResult smooth(const SmoothingRequest& request) const;

  /// A fallback without the solver, joint mode only: the request's joint targets become the
  /// control points of the spline after the three that the current state fixes, the last one
  /// three times over, so that it ends at rest on it. The spline passes near the targets (a
  /// B-spline approximates its control points), not through them; the waypoint errors are
  /// reported, not enforced. Knots are the chunk's period apart, or further by the smallest
  /// stretch of smooth()'s ladder (up to max_time_scale) at which the joint velocity,
  /// acceleration and jerk limits hold: the convex-hull property makes them exact between
  /// samples. Microseconds where smooth() takes milliseconds: for a loop whose smoothing ran out
  /// of time with no trajectory left to go on with, which would otherwise hold the arm, where
  /// the next step's smoothing times out again.
  /// Returns kSolved or kSlowedDown (time_scale), or kInfeasible with the reason when no
  /// stretch meets the limits or the samples fail validation (Cartesian speed, workspace).
  /// Throws WaypointsError on bad input, as smooth() does, and when the request has no joint
  /// targets or is in Cartesian mode.
  SmoothingResult follow_targets(const SmoothingRequest& request) const;

  const RobotModel& robot() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
