#pragma once
/// @file validator.hpp
/// The last gate before a publisher: every trajectory is checked against the joint position,
/// velocity, acceleration and jerk limits, the Cartesian speed, the workspace box, continuity
/// with the current state, and NaN. The first violation in time is named.

#include <cavla_common/types.hpp>
#include <optional>
#include <string>

#include "cavla_waypoints/robot_model.hpp"

namespace cavla {

/// What was violated, where and by how much.
struct Violation {
  std::string quantity;  ///< "position", "velocity", "acceleration", "jerk", "cartesian_speed",
                         ///< "workspace", "continuity_position", ..., "non_finite", "time"
  int joint = -1;        ///< 0-based joint (or axis for workspace), -1 when not per joint
  double time_s = 0.0;   ///< time from the trajectory start
  double value = 0.0;
  double limit = 0.0;

  /// e.g. "velocity of joint 3 at t = 0.124 s: 2.31 exceeds the limit 2.175"
  std::string to_string() const;
};

struct ValidationOptions {
  double relative_tolerance = 1e-6;    ///< on every limit
  double continuity_tolerance = 1e-6;  ///< on |first sample - current state|
};

/// The measured start state a trajectory must begin from (joint space).
struct JointStart {
  Eigen::VectorXd q, dq, ddq;
};

struct ValidationResult {
  bool valid = false;
  std::optional<Violation> violation;  ///< the first one in time when !valid
  int samples_checked = 0;
  /// "valid" or the violation's text.
  std::string message() const;
};

/// The position limit of joint `j` (0-based) that `q_rad` is past, beyond the options'
/// tolerance (rad); none when it is within. The validator's own test, for checks before planning.
std::optional<double> position_limit_passed(const Limits& limits, int j, double q_rad,
                                            const ValidationOptions& options = {});

/// Moves each waypoint's TCP position into the workspace box of `limits` shrunk by `margin_m`
/// (m, >= 0, less than half the box on every axis) on every axis, orientation untouched, and
/// returns how many waypoints moved. A policy's chunk may aim past the box (into the table when
/// it grasps low); a trajectory through such a target fails validate_trajectory.
int clamp_to_workspace(ActionChunk& chunk, const Limits& limits, double margin_m);

/// Checks a dense trajectory. Joint checks apply when samples carry q; Cartesian speed and the
/// workspace always apply. Never throws for a bad trajectory: that is what it reports.
ValidationResult validate_trajectory(const Trajectory& trajectory, const Limits& limits,
                                     const std::optional<JointStart>& current = std::nullopt,
                                     const ValidationOptions& options = {});

}  // namespace cavla
