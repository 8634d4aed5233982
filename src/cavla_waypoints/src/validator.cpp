#include "cavla_waypoints/validator.hpp"

#include <cmath>
#include <sstream>

#include "cavla_waypoints/errors.hpp"

namespace cavla {

std::string Violation::to_string() const {
  std::ostringstream s;
  s << quantity;
  if (joint >= 0) s << (quantity == "workspace" ? " axis " : " of joint ") << joint + 1;
  s << " at t = " << time_s << " s: " << value;
  if (quantity == "non_finite") {
    s << " is not finite";
  } else if (quantity.rfind("continuity", 0) == 0) {
    s << " differs from the current state by more than " << limit;
  } else if (quantity == "time") {
    s << " does not increase (previous " << limit << ")";
  } else {
    s << " exceeds the limit " << limit;
  }
  return s.str();
}

std::string ValidationResult::message() const { return valid ? "valid" : violation->to_string(); }

std::optional<double> position_limit_passed(const Limits& L, int j, double q_rad, const ValidationOptions& o) {
  const double margin = o.relative_tolerance * (L.position_max_rad(j) - L.position_min_rad(j));
  if (q_rad > L.position_max_rad(j) + margin) return L.position_max_rad(j);
  if (q_rad < L.position_min_rad(j) - margin) return L.position_min_rad(j);
  return std::nullopt;
}

ValidationResult validate_trajectory(const Trajectory& traj, const Limits& L, const std::optional<JointStart>& current,
                                     const ValidationOptions& o) {
  ValidationResult r;
  auto fail = [&](const std::string& quantity, int joint, double t, double value, double limit) {
    r.valid = false;
    r.violation = Violation{quantity, joint, t, value, limit};
    return r;
  };
  const double tol = 1.0 + o.relative_tolerance;
  const int n = L.num_joints();
  double previous_t = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < traj.samples.size(); ++i) {
    const TrajectorySample& s = traj.samples[i];
    ++r.samples_checked;
    if (!std::isfinite(s.t_s)) return fail("non_finite", -1, s.t_s, s.t_s, 0.0);
    if (!(s.t_s > previous_t)) return fail("time", -1, s.t_s, s.t_s, previous_t);
    const bool has_joints = s.q.size() > 0;
    if (has_joints) {
      if (s.q.size() != n || s.dq.size() != n || s.ddq.size() != n) {
        return fail("joint_count", -1, s.t_s, static_cast<double>(s.q.size()), n);
      }
      for (int j = 0; j < n; ++j) {
        if (!std::isfinite(s.q(j)) || !std::isfinite(s.dq(j)) || !std::isfinite(s.ddq(j))) {
          return fail("non_finite", j, s.t_s,
                      std::isfinite(s.q(j)) ? (std::isfinite(s.dq(j)) ? s.ddq(j) : s.dq(j)) : s.q(j), 0.0);
        }
        if (const auto limit = position_limit_passed(L, j, s.q(j), o))
          return fail("position", j, s.t_s, s.q(j), *limit);
        if (std::abs(s.dq(j)) > L.velocity_rad_s(j) * tol)
          return fail("velocity", j, s.t_s, s.dq(j), L.velocity_rad_s(j));
        if (std::abs(s.ddq(j)) > L.acceleration_rad_s2(j) * tol) {
          return fail("acceleration", j, s.t_s, s.ddq(j), L.acceleration_rad_s2(j));
        }
        if (i > 0) {
          const TrajectorySample& p = traj.samples[i - 1];
          const double jerk = (s.ddq(j) - p.ddq(j)) / (s.t_s - p.t_s);
          if (std::abs(jerk) > L.jerk_rad_s3(j) * tol) return fail("jerk", j, s.t_s, jerk, L.jerk_rad_s3(j));
        }
      }
      if (i == 0 && current) {
        const std::pair<const Eigen::VectorXd*, const Eigen::VectorXd*> pairs[3] = {
            {&s.q, &current->q}, {&s.dq, &current->dq}, {&s.ddq, &current->ddq}};
        const char* names[3] = {"continuity_position", "continuity_velocity", "continuity_acceleration"};
        for (int k = 0; k < 3; ++k) {
          if (pairs[k].second->size() != n)
            return fail(names[k], -1, s.t_s, static_cast<double>(pairs[k].second->size()), n);
          for (int j = 0; j < n; ++j) {
            const double d = std::abs((*pairs[k].first)(j) - (*pairs[k].second)(j));
            if (!(d <= o.continuity_tolerance)) return fail(names[k], j, s.t_s, d, o.continuity_tolerance);
          }
        }
      }
    }
    if (!s.X_BE.matrix().allFinite() || !s.V_BE.allFinite()) return fail("non_finite", -1, s.t_s, NAN, 0.0);
    const double speed = s.V_BE.tail<3>().norm();
    if (speed > L.cartesian_speed_m_s * tol) return fail("cartesian_speed", -1, s.t_s, speed, L.cartesian_speed_m_s);
    const Eigen::Vector3d p = s.X_BE.translation();
    for (int a = 0; a < 3; ++a) {
      if (p(a) > L.workspace_max_m(a)) return fail("workspace", a, s.t_s, p(a), L.workspace_max_m(a));
      if (p(a) < L.workspace_min_m(a)) return fail("workspace", a, s.t_s, p(a), L.workspace_min_m(a));
    }
    if (!(s.gripper >= 0.0 && s.gripper <= 1.0)) return fail("gripper", -1, s.t_s, s.gripper, 1.0);
    previous_t = s.t_s;
  }
  if (traj.samples.empty()) return fail("empty", -1, 0.0, 0.0, 0.0);
  r.valid = true;
  return r;
}

int clamp_to_workspace(ActionChunk& chunk, const Limits& limits, double margin_m) {
  const Eigen::Vector3d extent = limits.workspace_max_m - limits.workspace_min_m;
  if (!(margin_m >= 0.0) || !(2.0 * margin_m < extent.minCoeff())) {
    throw WaypointsError("clamp_to_workspace: margin_m = " + std::to_string(margin_m) +
                         ": expected >= 0 and less than half the workspace's smallest extent (" +
                         std::to_string(extent.minCoeff()) + " m)");
  }
  const Eigen::Vector3d lo = limits.workspace_min_m.array() + margin_m;
  const Eigen::Vector3d hi = limits.workspace_max_m.array() - margin_m;
  int moved = 0;
  for (Waypoint& w : chunk.waypoints) {
    const Eigen::Vector3d p = w.X_BE.translation();
    const Eigen::Vector3d inside = p.cwiseMax(lo).cwiseMin(hi);
    if (inside != p) {
      w.X_BE.translation() = inside;
      ++moved;
    }
  }
  return moved;
}

}  // namespace cavla
