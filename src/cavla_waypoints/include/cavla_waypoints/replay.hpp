#pragma once
/// @file replay.hpp
/// Replay recorded SE(3) waypoints through the smoother as a deployed policy would (a chunk of
/// K waypoints every policy period, smoothed from the exact state at the hand-off), and compare
/// what would be executed with what was recorded.

#include <cavla_common/episode.hpp>
#include <cavla_common/types.hpp>
#include <string>
#include <vector>

#include "cavla_waypoints/smoother.hpp"

namespace cavla {

/// Trajectory-against-ground-truth metrics (the `cavla replay` metrics.json fields).
struct ReplayMetrics {
  double ade_m = 0.0;         ///< mean position error at the recorded steps
  double fde_m = 0.0;         ///< position error at the last recorded step
  double rot_mean_deg = 0.0;  ///< mean rotation geodesic error
  double rot_max_deg = 0.0;
  double dtw_m = 0.0;             ///< dynamic time warping distance, mean per matched pair
  double frechet_m = 0.0;         ///< discrete Frechet distance
  double gripper_accuracy = 0.0;  ///< fraction of steps with the same binary gripper state
  double duration_ratio = 0.0;    ///< executed duration / recorded duration
};

/// Compares two pose sequences sampled at the same steps (sizes must match, >= 1).
ReplayMetrics compare_paths(const std::vector<Eigen::Isometry3d>& executed, const std::vector<double>& executed_gripper,
                            const std::vector<Eigen::Isometry3d>& recorded, const std::vector<double>& recorded_gripper,
                            double executed_duration_s, double recorded_duration_s);

struct ReplayOptions {
  int chunk_size = 8;      ///< K waypoints per chunk
  double period_s = 0.05;  ///< policy period = time between recorded steps
  SmoothingOptions smoothing;
};

struct ReplayResult {
  Trajectory executed;                       ///< the concatenated first periods of every chunk, then the last chunk
  std::vector<Eigen::Isometry3d> recorded;   ///< ground-truth poses, one per step
  std::vector<Eigen::Isometry3d> waypoints;  ///< the replayed waypoints, one per step
  std::vector<double> recorded_gripper;      ///< 0 / 1 per step
  std::vector<double> recorded_time_s;       ///< step i at i * period_s
  ReplayMetrics metrics;
  int chunks = 0;
  int slowed_down = 0;
  int refused = 0;      ///< chunks the smoother refused (replay then stops)
  std::string refusal;  ///< why, when refused > 0
  std::vector<double> chunk_solve_ms;
};

/// Replays `waypoints` (T x 8: xyz, wxyz, gripper, one row per step at period_s) from rest at
/// the IK solution of the first row, and compares the executed poses at the step times with
/// `ground_truth` (T recorded poses, e.g. obs/ee_pos + obs/ee_ori), or with the waypoints
/// themselves when it is null. Throws WaypointsError when T < 2, sizes differ, or the first
/// pose is unreachable.
ReplayResult replay_waypoints(const WaypointSmoother& smoother, const RowMatrixXd& waypoints,
                              const ReplayOptions& options = {},
                              const std::vector<Eigen::Isometry3d>* ground_truth = nullptr);

}  // namespace cavla
