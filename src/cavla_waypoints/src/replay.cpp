#include "cavla_waypoints/replay.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cavla_waypoints/errors.hpp"

namespace cavla {

ReplayMetrics compare_paths(const std::vector<Eigen::Isometry3d>& executed, const std::vector<double>& executed_gripper,
                            const std::vector<Eigen::Isometry3d>& recorded, const std::vector<double>& recorded_gripper,
                            double executed_duration_s, double recorded_duration_s) {
  const size_t n = recorded.size();
  if (n == 0 || executed.size() != n || executed_gripper.size() != n || recorded_gripper.size() != n) {
    throw WaypointsError("compare_paths: sequences must be non-empty and of equal length");
  }
  ReplayMetrics m;
  size_t same_gripper = 0;
  for (size_t i = 0; i < n; ++i) {
    const double e = (executed[i].translation() - recorded[i].translation()).norm();
    const double r = rotation_error(recorded[i].linear(), executed[i].linear()).norm() * 180.0 / M_PI;
    m.ade_m += e / n;
    m.rot_mean_deg += r / n;
    m.rot_max_deg = std::max(m.rot_max_deg, r);
    same_gripper += (executed_gripper[i] >= 0.5) == (recorded_gripper[i] >= 0.5) ? 1 : 0;
  }
  m.fde_m = (executed.back().translation() - recorded.back().translation()).norm();
  m.gripper_accuracy = static_cast<double>(same_gripper) / n;
  m.duration_ratio = recorded_duration_s > 0.0 ? executed_duration_s / recorded_duration_s : 1.0;

  // DTW (sum of matched distances, normalized by the path length of the alignment) and the
  // discrete Frechet distance (min over couplings of the max matched distance), both O(n^2).
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> dtw((n + 1) * (n + 1), inf), steps((n + 1) * (n + 1), 0.0), fr(n * n, 0.0);
  auto at = [n](size_t i, size_t j) { return i * (n + 1) + j; };
  dtw[at(0, 0)] = 0.0;
  for (size_t i = 1; i <= n; ++i) {
    for (size_t j = 1; j <= n; ++j) {
      const double d = (executed[i - 1].translation() - recorded[j - 1].translation()).norm();
      size_t best = at(i - 1, j - 1);
      if (dtw[at(i - 1, j)] < dtw[best]) best = at(i - 1, j);
      if (dtw[at(i, j - 1)] < dtw[best]) best = at(i, j - 1);
      dtw[at(i, j)] = d + dtw[best];
      steps[at(i, j)] = steps[best] + 1.0;
      double prev;
      if (i == 1 && j == 1) {
        prev = 0.0;
      } else if (i == 1) {
        prev = fr[(j - 2)];
      } else if (j == 1) {
        prev = fr[(i - 2) * n];
      } else {
        prev = std::min({fr[(i - 2) * n + (j - 2)], fr[(i - 2) * n + (j - 1)], fr[(i - 1) * n + (j - 2)]});
      }
      fr[(i - 1) * n + (j - 1)] = std::max(prev, d);
    }
  }
  m.dtw_m = dtw[at(n, n)] / steps[at(n, n)];
  m.frechet_m = fr[n * n - 1];
  return m;
}

ReplayResult replay_waypoints(const WaypointSmoother& smoother, const RowMatrixXd& waypoints, const ReplayOptions& o,
                              const std::vector<Eigen::Isometry3d>* ground_truth) {
  const RobotModel& robot = smoother.robot();
  const Eigen::Index T = waypoints.rows();
  if (T < 2 || waypoints.cols() != 8) throw WaypointsError("replay: expected at least 2 waypoint rows of 8 columns");
  if (o.chunk_size < 1 || !(o.period_s > 0.0)) throw WaypointsError("replay: chunk_size must be >= 1 and period_s > 0");
  ReplayResult out;
  for (Eigen::Index t = 0; t < T; ++t) {
    const Waypoint w =
        Waypoint::from_row(waypoints.row(t).transpose(), 0.0, "replay waypoint row " + std::to_string(t));
    out.waypoints.push_back(w.X_BE);
    out.recorded_gripper.push_back(w.gripper >= 0.5 ? 1.0 : 0.0);
    out.recorded_time_s.push_back(o.period_s * static_cast<double>(t));
  }
  if (ground_truth && ground_truth->size() != out.waypoints.size()) {
    throw WaypointsError("replay: ground truth has " + std::to_string(ground_truth->size()) + " poses for " +
                         std::to_string(T) + " waypoints");
  }
  out.recorded = ground_truth ? *ground_truth : out.waypoints;
  const IkResult ik = robot.inverse_kinematics(out.waypoints.front(), robot.rest_posture());
  if (ik.status != IkStatus::kSolved) {
    throw WaypointsError("replay: the first recorded pose is unreachable (" + std::string(to_string(ik.status)) + ", " +
                         std::to_string(ik.position_error_m * 1e3) + " mm off)");
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(robot.num_joints());
  const bool joint = o.smoothing.mode == SmoothingMode::kJoint;
  SmoothingRequest req;
  req.options = o.smoothing;
  req.current =
      joint ? SmoothingRequest::joint_state(ik.q, zero, zero, out.recorded_gripper.front())
            : SmoothingRequest::cartesian_state(out.waypoints.front(), Vector6d::Zero(), out.recorded_gripper.front());
  out.executed.sample_period_s = o.smoothing.output_period_s;
  if (joint) out.executed.joint_names = robot.joint_names();
  const int keep = static_cast<int>(std::lround(o.period_s / o.smoothing.output_period_s));  // samples per period
  std::optional<SmoothingResult> previous;
  for (Eigen::Index step = 0; step + 1 < T; ++step) {
    // The chunk: the next K recorded steps (fewer at the end; the last chunk ends at rest).
    req.chunk = ActionChunk{};
    req.chunk.period_s = o.period_s;
    for (Eigen::Index k = 1; k <= o.chunk_size && step + k < T; ++k) {
      Waypoint w;
      w.time_from_start_s = o.period_s * static_cast<double>(k);
      w.X_BE = out.waypoints[static_cast<size_t>(step + k)];
      w.gripper = out.recorded_gripper[static_cast<size_t>(step + k)];
      req.chunk.waypoints.push_back(w);
    }
    const bool last = step + static_cast<Eigen::Index>(req.chunk.waypoints.size()) + 1 >= T;
    req.options.final_chunk = last;
    if (previous) {
      req.current = previous->state_at(o.period_s, out.recorded_gripper[static_cast<size_t>(step)]);
      req.warm_start = previous->spline;
      req.warm_start_offset_s = o.period_s;
    }
    SmoothingResult r = smoother.smooth(req);
    ++out.chunks;
    out.chunk_solve_ms.push_back(r.solve_time_ms);
    if (!r.ok()) {
      ++out.refused;
      out.refusal = "chunk " + std::to_string(step) + ": " + to_string(r.status) + ": " + r.message;
      break;
    }
    if (r.status == SmoothingStatus::kSlowedDown) ++out.slowed_down;
    // Execute one policy period of it (all of it for the last chunk), then replan.
    const double t_offset =
        out.executed.samples.empty() ? 0.0 : out.executed.samples.back().t_s + o.smoothing.output_period_s;
    const size_t n =
        last ? r.trajectory.samples.size() : std::min<size_t>(static_cast<size_t>(keep), r.trajectory.samples.size());
    for (size_t i = 0; i < n; ++i) {
      TrajectorySample s = r.trajectory.samples[i];
      s.t_s += t_offset;
      out.executed.samples.push_back(std::move(s));
    }
    previous = std::move(r);
    if (last) break;
  }
  // Executed poses at the recorded step times (the last executed sample past the end).
  std::vector<Eigen::Isometry3d> executed;
  std::vector<double> gripper;
  for (size_t i = 0; i < out.recorded.size(); ++i) {
    const size_t idx = std::min(out.executed.samples.size() - 1, static_cast<size_t>(i) * static_cast<size_t>(keep));
    executed.push_back(out.executed.samples.empty() ? out.waypoints.front() : out.executed.samples[idx].X_BE);
    gripper.push_back(out.executed.samples.empty() ? 0.0 : out.executed.samples[idx].gripper);
  }
  out.metrics = compare_paths(executed, gripper, out.recorded, out.recorded_gripper, out.executed.duration_s(),
                              out.recorded_time_s.back());
  return out;
}

}  // namespace cavla
