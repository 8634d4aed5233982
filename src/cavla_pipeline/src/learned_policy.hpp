#pragma once
// Private to `cavla` (with cavla_core): a trained CavlaPolicy driving a robot, as the paper's
// loop runs it: the narrative and entities once per task; every step the tracked ROI, the
// policy's chunk, the chunk smoothed from the measured state into a joint trajectory, and its
// validation. One PolicyStep serves the bench (`sim eval --policy`), the open-loop replay and
// the latency benchmark, so that all three run the same loop.

#include <cavla_common/episode.hpp>
#include <cavla_common/task.hpp>
#include <cavla_core/policy.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/policy.hpp>
#include <cavla_waypoints/reach.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "chunk_execution.hpp"

namespace cavla::cli {

/// Wall time of each stage of one step, in milliseconds.
struct StageTimes {
  double roi_ms = 0.0;       ///< the ROI tracker's update and the patch weights
  double depth_ms = 0.0;     ///< the depth branch of every camera (inside the policy)
  double network_ms = 0.0;   ///< the network's forward pass (inside the policy)
  double reach_ms = 0.0;     ///< the obstacle map, the blocked check and, when blocked, OMPL
  double smooth_ms = 0.0;    ///< Ipopt smoothing from the measured state
  double validate_ms = 0.0;  ///< the limits and continuity check
};

/// What one step decided.
struct StepCommand {
  ActionChunk chunk;                     ///< the policy's K waypoints (blended when ensembled)
  std::optional<Trajectory> trajectory;  ///< none: hold, for the reason in `refusal`
  std::string refusal;                   ///< why there is no trajectory (smoothing or validation)
  /// No trajectory, but the one sent last goes on: smoothing ran out of its time budget while
  /// that one (validated when it was sent) still covers more than a period. Not a hold.
  bool keep_running = false;
  /// OMPL's answer, on the step it arrives: the way was blocked (or the arm goes back to rest
  /// between motions) and a reach was planned on a worker thread while the steps held.
  std::optional<ReachStatus> reach;
  double gripper_width_m = 0.0;  ///< from the chunk's third waypoint (kGripperLookahead)
  std::size_t subtask = 0;       ///< the motion of a compound this step ran, from 0 (Narrative::subtasks)
  double time_scale = 1.0;       ///< > 1 when the smoother slowed the chunk down
  /// Smoothing ran out of time with nothing left running: the trajectory follows the joint
  /// targets without the solver (WaypointSmoother::follow_targets).
  bool followed_targets = false;
  int solver_iterations = 0;  ///< Ipopt's, over every attempt
  /// Smoothing handed off from the running trajectory, warm-started from it; false: from the
  /// measured state, cold (the first step, after a hold, or the arm not where the plan says).
  bool warm_start = false;
  /// Waypoints whose TCP target lay outside the workspace box (less 5 mm) and was moved inside
  /// it before smoothing; `chunk` keeps the policy's own.
  int clamped_waypoints = 0;
  /// When the chunk's end came closer to an obstacle than the loop allows (a grasp beside a
  /// taller neighbour): how far above that end its TCP targets were floored (m), else 0.
  double floor_raise_m = 0.0;
  /// How long (s) the open hand has stood within 1 cm of one spot, over the steps whose chunk
  /// went out (StallWatch): the policy at a fixed point of its own, which no hold explains.
  /// None at a step whose chunk did not go out (the watch is not updated then).
  std::optional<double> still_s;
  /// This step made that stillness a stall (2 s): true once per stall.
  bool stall_began = false;
  StageTimes times;
};

class PolicyStep {
 public:
  /// `checkpoint`: a checkpoint directory or its TorchScript export. `period_s`: the loop's
  /// period (s, > 0), the time a step has from frames in to trajectory published; smoothing
  /// gets what the earlier stages leave of it. With Execution::kEnsembled each chunk is blended
  /// with the earlier ones (ChunkEnsemble) before the gripper command and smoothing; when a
  /// step runs is the caller's business (ChunkExecution).
  PolicyStep(const RobotModel& robot, const std::string& checkpoint, const std::string& catalog_path,
             const std::string& lexicon_path, double period_s, Execution execution);
  ~PolicyStep();
  /// Once per task: entities, the narrative, and a fresh ROI tracker.
  void reset(const TaskSpec& task);
  /// Once per task too, on its first frames: the entities' detection in the static camera (the
  /// initial ROI mask), which the steps after track. Call it before the first step, so that no
  /// step's period pays for it (14 to 27 ms). Returns its time (ms); 0 when already detected or
  /// without that camera's frame. Nothing detected: the first step tries again.
  double detect(const PolicyInput& input);
  /// `smooth` = false stops after the policy (open-loop prediction needs no trajectory).
  /// Each trajectory starts from the previous one's state at the input's stamp (continuous
  /// velocity and acceleration, warm-started), or from the measured state after a hold, a
  /// refusal, or when the arm is more than 0.02 rad from where that trajectory says. A step
  /// whose smoothing times out keeps the running trajectory when it lasts another period, and
  /// otherwise follows the chunk's joint targets without the solver.
  /// `started`: when the caller began the step (took the frames in); the period, and so the
  /// smoothing budget, counts from there. Default: the call itself.
  StepCommand step(const PolicyInput& input, bool smooth = true,
                   std::optional<std::chrono::steady_clock::time_point> started = std::nullopt);
  /// The caller held instead of sending the last trajectory: the next starts from the measured state.
  void held();
  const CavlaPolicy& policy() const;
  const TaskContext& task() const;

 private:
  StepCommand plan(const PolicyInput& input, bool smooth, std::chrono::steady_clock::time_point started);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A factory of bench policies for `checkpoint` (a CavlaPolicy directory or its export), called
/// every `period_s` (s) of simulated time, executing chunks as `execution` says.
PolicyFactory learned_policy_factory(const std::string& checkpoint, const std::string& catalog_path,
                                     const std::string& lexicon_path, double period_s, Execution execution);

/// Open-loop prediction along a recorded demo: at every step the policy reads the recorded
/// frames and state and predicts a chunk; row t + 1 is its first waypoint (row 0 is the
/// recording's), as T x 8 [x y z qw qx qy qz gripper] for `cavla replay --policy`.
RowMatrixXd predict_waypoints(const std::string& checkpoint, const EpisodeFileInfo& info, const Episode& demo,
                              const RobotModel& robot, const std::string& catalog_path,
                              const std::string& lexicon_path);

}  // namespace cavla::cli
