#pragma once
/// @file evaluation.hpp
/// Closed-loop success evaluation over a suite, and demonstration generation with the expert.
///
/// @code
///   const auto suite = cavla::Suite::load("configs/suites/tabletop10.yaml");
///   cavla::EvalOptions options;
///   options.trials = 20;
///   const cavla::EvalResult r = cavla::evaluate(suite, expert_factory, options);
///   std::cout << cavla::to_markdown(r);
/// @endcode

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cavla_sim/policy.hpp"
#include "cavla_sim/rollout.hpp"
#include "cavla_sim/suite.hpp"

namespace cavla {

/// Wilson score interval (95%) of k successes in n trials; [0, 1] when n = 0.
std::array<double, 2> wilson_interval(int successes, int trials, double z = 1.959963985);

/// The seed of trial `trial` of the task at `task_index`: independent of which other tasks run.
std::uint64_t episode_seed(std::uint64_t seed, std::size_t task_index, int trial);

/// Everything an episode of a suite needs, loaded once.
struct BenchSetup {
  RobotModel robot;
  Catalog catalog;
  std::vector<CameraModel> cameras;
  static BenchSetup load(const Suite& suite);
};

/// Builds the scene of `task` for `seed` and a simulation of it with the arm at rest, or at
/// `q_initial` when given.
std::unique_ptr<Simulation> make_simulation(const BenchSetup& setup, const TaskSpec& task, std::uint64_t seed,
                                            bool rendering, const std::optional<Eigen::VectorXd>& q_initial = {});

/// The rest posture with each joint moved by a uniform draw in [-jitter_rad, jitter_rad] (seeded
/// by `seed`), kept 0.05 rad inside the position limits. jitter_rad = 0 is the rest posture.
Eigen::VectorXd jittered_rest_posture(const RobotModel& robot, std::uint64_t seed, double jitter_rad);

/// Where the TCP of a near-object start may be, around the object the task picks first.
struct NearObjectStart {
  double max_offset_m = 0.10;     ///< horizontal distance from the object's axis, uniform in the disk
  double min_above_top_m = 0.02;  ///< the open fingertips' clearance above the object's top, at least
  double max_above_top_m = 0.14;  ///< and at most
  double max_yaw_rad = 0.4;       ///< the TCP's yaw about the vertical, from the rest posture's
};

/// A start configuration with the TCP at a seeded draw of `where` around the object of the task's
/// first goal atom (pointing down as at rest), solved by IK from the rest posture: the states a
/// policy passes through when it comes close but off, labelled by the expert from there
/// (ARCHITECTURE.md, "Start poses"). nullopt when the IK finds no solution inside the limits.
/// Throws SimError when the goal names no object of the scene.
std::optional<Eigen::VectorXd> near_object_start(const RobotModel& robot, const Scene& scene, const TaskSpec& task,
                                                 std::uint64_t seed, const NearObjectStart& where = {});

/// Makes a fresh policy (one per evaluation; reset per episode).
using PolicyFactory = std::function<std::unique_ptr<Policy>(const BenchSetup&)>;
/// Progress: episodes done, episodes in all, the task being run.
using ProgressCallback = std::function<void(int done, int total, const std::string& task)>;
/// Called for the frames of episodes that are recorded as videos.
using VideoCallback =
    std::function<void(const std::string& task, int trial, int step, const std::map<std::string, RgbdFrame>& frames)>;

/// One episode run some other way than an in-process rollout: over DDS with the policy in
/// another process (`cavla sim eval --transport dds`). It drives `sim` and reports like run_rollout.
using EpisodeRunner =
    std::function<RolloutResult(Simulation& sim, const TaskSpec& task, const std::string& task_id, int trial,
                                const RolloutOptions& options, const FrameCallback& on_frames)>;

struct EvalOptions {
  std::string split = "all";  ///< seen, similar, unseen or all
  int split_index = 0;
  std::vector<std::string> only_tasks;  ///< restrict to these ids
  int trials = 10;
  std::uint64_t seed = 0;
  std::optional<int> max_steps;  ///< control steps per episode; default: the suite task's
  int video_episodes = 0;        ///< the first K episodes go to on_video
  VideoCallback on_video;
  /// The first K episodes are also written as demos (LIBERO layout, failures too) to
  /// record_dir/<task>.hdf5, demo_<trial>, for `cavla replay` and `cavla train`.
  int record_episodes = 0;
  std::string record_dir;
  /// Set: every episode runs through it (no recording), and `policy_name` names the policy in
  /// the results in place of the factory's policy, which is then not made.
  EpisodeRunner runner;
  std::string policy_name;
  ProgressCallback on_progress;
};

struct TaskResult {
  std::string task, split, instruction;
  int trials = 0, successes = 0;
  double rate = 0.0;
  std::array<double, 2> ci95{0.0, 1.0};
  double mean_steps = 0.0;
  std::vector<std::string> failures;  ///< "trial N (seed S): why", one per failed trial
};

struct EvalResult {
  std::string suite, policy;
  std::uint64_t seed = 0;
  std::vector<TaskResult> tasks;
  std::vector<std::string> recordings;  ///< the files of EvalOptions::record_episodes
  double wall_s = 0.0;
  int episodes() const;
};

EvalResult evaluate(const Suite& suite, const PolicyFactory& make_policy, const EvalOptions& options);

/// The `sim eval` results.json object (see "Machine-readable outputs" in the design brief).
nlohmann::json to_json(const EvalResult& r);
/// A table per split, then the failures.
std::string to_markdown(const EvalResult& r);

struct GenerateOptions {
  int episodes = 50;     ///< successful demos to keep
  int max_attempts = 0;  ///< 0: 2 x episodes + 10 (4 x with a lead_policy)
  std::uint64_t seed = 0;
  /// Each demo starts at jittered_rest_posture(robot, its seed, start_jitter_rad), so that the
  /// arm's pose alone does not tell which way a demo goes (ARCHITECTURE.md, "Start poses").
  double start_jitter_rad = 0.0;
  /// The share of demos (a seeded draw per demo) that start at near_object_start instead; the
  /// rest, and any whose IK fails, start at the jittered rest posture.
  double near_object_fraction = 0.0;
  NearObjectStart near_object;
  /// DAgger (ARCHITECTURE.md, "Demos from the policy's states"). Set: each attempt first runs
  /// this policy (made once) from the attempt's start for a seeded number of control steps,
  /// uniform in handover_steps, then the arm holds for handover_settle_s and the expert takes
  /// over from the state the policy reached. Only the expert's part is recorded, so the demo
  /// labels the policy's own states. An attempt whose lead policy already succeeds records
  /// nothing (GenerateResult::lead_successes).
  PolicyFactory lead_policy;
  std::array<int, 2> handover_steps{20, 300};
  double handover_settle_s = 0.3;
  ProgressCallback on_progress;
};

struct GenerateResult {
  std::string task, path;
  int attempts = 0, kept = 0;
  int near_object_starts = 0;       ///< attempts that started at near_object_start
  int lead_successes = 0;           ///< attempts whose lead policy met the goals before the handover
  std::vector<int> handover_steps;  ///< per kept demo, the lead policy's steps before it
  double success_rate = 0.0;
  double wall_s = 0.0;
  std::vector<std::string> failures;
};

/// Records expert demos of one suite task into `path` (one HDF5 file, demo_0..demo_{N-1}).
/// Only successful demos are kept.
GenerateResult generate_demos(const Suite& suite, std::size_t task_index, const BenchSetup& setup,
                              const std::string& path, const GenerateOptions& options);

}  // namespace cavla
