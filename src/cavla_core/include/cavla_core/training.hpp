#pragma once
/// @file training.hpp
/// Training from demonstrations in the LIBERO HDF5 layout (the workspace's additions: depth,
/// waypoints, cameras), without libtorch in the caller.
///
/// @code
///   cavla::Trainer trainer(cavla::PolicyConfig::load("configs/train/default.yaml"), "runs/train/default");
///   cavla::Decomposer narrator;
///   trainer.load_data({"data/pick_soda_can_green.hdf5"}, narrator, roi_source, "configs/depth/default.yaml");
///   const cavla::TrainSummary s = trainer.run();   // checkpoints in runs/train/default/checkpoint
/// @endcode

#include <Eigen/Core>
#include <cavla_common/episode.hpp>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_core/narrative.hpp"
#include "cavla_core/policy_config.hpp"

namespace cavla {

/// The ROI of one recorded step, as the deployed loop would compute it.
struct RoiSample {
  Eigen::MatrixXf weights;  ///< the static camera's patch weights, static_grid x static_grid
  /// Each of the task's entities' position (its mask's top-face centre), base frame, m
  /// (TaskContext::entity_positions_B).
  std::vector<std::optional<Eigen::Vector3f>> entity_positions_B;
};

/// The ROI of step `step` of a demo, or none (that step trains without ROI). The command line
/// builds it from cavla_roi.
using RoiSource = std::function<std::optional<RoiSample>(const std::string& file, const Episode& demo, int step)>;

/// One row of metrics.csv.
struct TrainMetrics {
  int step = 0;
  double lr = 0.0;
  double train_l1 = 0.0;                  ///< mean over the steps since the last row
  std::optional<double> val_l1;           ///< normalized L1 on the held-out demos (512 samples; all at the end)
  std::optional<double> val_position_cm;  ///< mean waypoint position error
  std::optional<double> val_gripper_accuracy;
  double elapsed_s = 0.0;
};

struct TrainSummary {
  int steps = 0;
  int train_samples = 0, val_samples = 0, demos = 0;
  std::vector<TrainMetrics> metrics;  ///< also in OUT/metrics.csv
  std::string checkpoint;             ///< OUT/checkpoint
  double wall_s = 0.0;                ///< s, with the runs before a resume
  std::int64_t parameters = 0;
  std::vector<std::string> warnings;
};

/// Whether step `t` of a recording is one training skips (OpenVLA's no-op filter): the next
/// `chunk` recorded poses stay within 1 mm and 1 degree of the current one, the gripper command
/// stays the same, and the fingers already are where that command sends them (closed: narrower
/// than the recording's widest opening by 4 mm or more). Such steps look alike and are followed
/// by different actions (the wait before a release), which no policy can learn; a step whose
/// command the fingers have not yet followed (just after a release is commanded) is kept, so
/// that a policy learns to issue the command where it sees the object held in place.
bool is_idle_step(const Episode& e, int t, int chunk);

/// Whether step `t` of a recording starts a move from rest: the TCP moved less than 0.5 mm over
/// the step before (step 0: a recording starts at rest), the gripper command stays the same
/// over the next `chunk` steps, and by their end the TCP is more than 2 mm away. The scripted
/// expert starts every segment from rest on a minimum-jerk ramp (0.4 mm in the first step of a
/// 10 cm descent), and every DAgger demo from the policy's own state after a settle. A policy
/// that reads no velocity learns there that its own states begin slowly; the closed loop runs
/// only a chunk's first period before it plans again, and the arm creeps
/// (TrainingOptions::skip_rest_starts, docs/ARCHITECTURE.md).
bool is_rest_start(const Episode& e, int t, int chunk);

class Trainer {
 public:
  /// `out_dir` receives checkpoint/, metrics.csv and train.json.
  Trainer(PolicyConfig config, std::string out_dir);
  ~Trainer();

  /// Reads every demo of `files`, narrates each task once with `narrator`, and samples each
  /// frame's depth with the depth config (num_points from the model). Files without depth
  /// (genuine LIBERO) switch the depth branch off, with a warning. Every `frame_stride`-th
  /// step is a sample. Throws Error on unreadable files, CoreError on a mismatch with the
  /// model's cameras or image size.
  void load_data(const std::vector<std::string>& files, NarrativeProvider& narrator, const RoiSource& roi,
                 const std::string& depth_config_path, int frame_stride = 1,
                 const std::function<void(int done, int total)>& progress = {});
  /// Fine-tunes `checkpoint` instead of training from scratch: with lora_rank > 0 the base is
  /// frozen and rank-r adapters, the depth encoders and the heads train; the adapters are
  /// saved apart (adapters.pt).
  void finetune_from(const std::string& checkpoint, int lora_rank, double lora_alpha = 16.0);
  /// Continues from OUT/checkpoint when it exists: weights, optimizer, step, random state and the
  /// metrics so far, so that the run ends as one never cut off would (its wall time aside).
  /// False if there is none.
  bool resume();
  /// Trains for the config's steps (from the resumed step). `progress` is called every step.
  TrainSummary run(const std::function<void(const TrainMetrics& latest, int steps)>& progress = {});

  /// The samples' ROI-enabled draw of the last run: enabled / drawn (the 1 - roi_disable_rate check).
  double roi_enabled_share() const;
  const PolicyConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
