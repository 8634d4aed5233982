#pragma once
/// @file policy.hpp
/// The trained policy (CavlaPolicy: cavla_sim's Policy is the bench's interface that drives a
/// simulation) for callers that do not compile libtorch (the command line, the bench,
/// the deployed loop): load a checkpoint, set the task once, then act at every step.
///
/// @code
///   cavla::CavlaPolicy policy = cavla::CavlaPolicy::load("test_data/models/default");
///   cavla::TaskContext task{instruction, cavla::Decomposer().narrate(instruction), std::nullopt, {}};
///   policy.set_task(task);                       // the narrative is encoded once
///   task.roi_weights = roi.patch_weights;        // this step's tracked ROI (8 x 8)
///   task.entity_positions_B = {p_B_object, p_B_area};   // and where its entities are
///   const cavla::ActionChunk chunk = policy.act(input, task);   // K absolute SE(3) waypoints
/// @endcode

#include <Eigen/Core>
#include <cavla_common/episode.hpp>
#include <cavla_common/types.hpp>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_core/narrative.hpp"
#include "cavla_core/policy_config.hpp"

namespace cavla {

/// What the policy sees at one step.
struct PolicyInput {
  std::map<std::string, RgbdFrame> frames;     ///< by camera name: RGB and depth
  std::map<std::string, CameraModel> cameras;  ///< the frames' camera models (a wrist camera's X_BC now)
  RobotState robot;                            ///< q, X_BE, gripper width
};

/// Step `step` of a recording as the policy would have seen it: each of `cameras`' frame and
/// model, the joints, the TCP pose and the gripper width. Throws CoreError when the recording
/// has no joint states, InvalidArgument on an unknown camera or step.
PolicyInput recorded_input(const EpisodeFileInfo& info, const Episode& e, const std::vector<std::string>& cameras,
                           int step);

/// What the policy knows of the task: computed once before the rollout, except the ROI.
struct TaskContext {
  std::string instruction;
  Narrative narrative;                         ///< its steps are read when the model uses CoT
  std::optional<Eigen::MatrixXf> roi_weights;  ///< static_grid x static_grid in [0, 1]; none = no ROI
  /// With the ROI: this step's position of each entity (its mask's top-face centre), base frame, m, in the order of
  /// the task's entities (objects first); none = not seen. The model reads the first
  /// ModelOptions::roi_entities of them.
  std::vector<std::optional<Eigen::Vector3f>> entity_positions_B;
};

/// The checkpoint's description (model.json): what was trained, on what, for how long.
struct CheckpointInfo {
  std::string format;  ///< "cavla_policy"
  int version = 0;
  ModelOptions model;
  std::int64_t parameters = 0;
  nlohmann::json training;  ///< steps, data, final validation figures
};

/// Wall time of the last act(), in milliseconds.
struct ActTimes {
  double depth_ms = 0.0;    ///< the depth branch of every camera (filtering, sampling)
  double network_ms = 0.0;  ///< the network's forward pass and the chunk's decoding
};

class CavlaPolicy {
 public:
  /// Loads a checkpoint directory (model.json, weights.pt, depth.yaml; adapters.pt when trained
  /// with LoRA, merged on load when `merge_lora`), or a TorchScript file that
  /// export_torchscript() wrote. Throws CoreError when files are missing, or when the format,
  /// version or architecture differ, naming both.
  static CavlaPolicy load(const std::string& path, bool merge_lora = true);
  /// Loads a TorchScript export (what load() does for a file).
  static CavlaPolicy load_torchscript(const std::string& file);
  /// A policy of shape `model` with initial weights (seeded), unit normalization and the
  /// vocabulary of `texts`: what `cavla bench policy` times when no checkpoint is given.
  static CavlaPolicy untrained(const ModelOptions& model, const std::string& depth_config_path,
                               const std::vector<std::string>& texts = {}, std::uint64_t seed = 0);
  ~CavlaPolicy();
  CavlaPolicy(CavlaPolicy&&) noexcept;
  CavlaPolicy& operator=(CavlaPolicy&&) noexcept;

  /// Encodes the task's text (the narrative, or the instruction without CoT) for the next acts.
  void set_task(const TaskContext& task);
  /// One chunk of K absolute waypoints at the model's control period. Calls set_task when the
  /// task's text changed. Callers may come from any thread; concurrent calls take turns. After
  /// the first calls, a call allocates and frees the same memory each time (a test holds it). Throws CoreError naming a
  /// missing camera, a frame of the wrong size, NaN in the proprioception or an ROI grid of the wrong shape.
  /// A model with ModelOptions::proprio_velocity reads the TCP's velocity from this state and the
  /// last act's (tcp_velocity over the difference of their `robot.stamp_s`): zero at the first
  /// act, after a gap, and when the clock went back (a new episode).
  ActionChunk act(const PolicyInput& input, const TaskContext& task);

  /// Writes the policy as one self-contained TorchScript file: the network traced at batch 1,
  /// forward(image_<camera>..., points_<camera>..., has_depth, proprio, text, roi_weights,
  /// roi_enabled) -> 1 x K x 10 normalized actions, with model.json (tokenizer, normalizers)
  /// and depth.yaml stored as the archive's extra files. It loads with load() here, or with
  /// torch::jit::load in any libtorch program. Throws CoreError for a policy that was itself
  /// loaded from TorchScript.
  void export_torchscript(const std::string& file);
  /// True when the network runs as a TorchScript module.
  bool is_torchscript() const;

  const CheckpointInfo& info() const;
  ActTimes last_times() const;
  /// libtorch's intra-op threads (process-wide).
  static void set_threads(int threads);

 private:
  CavlaPolicy();
  void finish_loading(const std::string& depth_source, std::int64_t parameters);
  void encode_task(const TaskContext& task);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
