#pragma once
// Private to the `cavla` executable: each verb group registers its subcommands on the app.
// A verb's callback throws cavla::Error (or a package's own error) on bad input; main()
// turns that into "cavla: error: ..." and exit code 1.

#include <CLI/CLI.hpp>
#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/participant.hpp>
#include <cavla_common/config.hpp>
#include <cavla_common/types.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "chunk_execution.hpp"

namespace cavla::cli {

/// Every 10th sample of a 1 kHz trajectory goes out (10 ms apart), as the bridge's default:
/// what `cavla run` sends, and `bench pipeline` as it does.
constexpr int kTrajectoryStride = 10;

void add_task_verbs(CLI::App& app);        // cli_task.cpp
void add_episode_verbs(CLI::App& app);     // cli_episode.cpp
void add_waypoints_verbs(CLI::App& app);   // cli_waypoints.cpp
void add_bench_verbs(CLI::App& app);       // cli_waypoints.cpp (bench waypoints)
void add_replay_verbs(CLI::App& app);      // cli_replay.cpp
void add_sim_verbs(CLI::App& app);         // cli_sim.cpp
void add_sim_bench_verb(CLI::App& bench);  // cli_sim.cpp (bench sim)
void add_sim_serve_verb(CLI::App& sim);    // cli_serve.cpp (sim serve, over cavla_bridge)
void add_depth_verbs(CLI::App& app);       // cli_depth.cpp
void add_bridge_verbs(CLI::App& app);      // cli_bridge.cpp (and bench bridge)
void add_bridge_bench_verb(CLI::App& bench);
void add_roi_verbs(CLI::App& app);  // cli_roi.cpp (and bench roi)
void add_roi_bench_verb(CLI::App& bench);
#ifdef CAVLA_HAVE_CORE
void add_policy_verbs(CLI::App& app);           // cli_policy.cpp: train
void add_export_verb(CLI::App& app);            // cli_policy.cpp: export (TorchScript)
void add_run_verb(CLI::App& app);               // cli_run.cpp: run (the deployed loop)
void add_policy_bench_verb(CLI::App& bench);    // cli_policy.cpp: bench policy
void add_pipeline_bench_verb(CLI::App& bench);  // cli_bench_pipeline.cpp: bench pipeline
#endif
/// bench depth: cli_bench_depth.cpp when the PointNet encoder was built, else an error (cli_depth.cpp).
void add_depth_bench_verb(CLI::App& bench);

// The deploy config's shared parts (cli_serve.cpp), for `sim serve`, `run` and `bench pipeline`.
/// The `dds:` block (domain, transport, profiles), every key checked.
BridgeOptions bridge_options(const ConfigNode& dds);
/// A controller of `robot`'s joints and limits (no fingers, default timing).
ControllerOptions controller_options(const RobotModel& robot);
/// One physics step of the bench under an external controller: the controller's setpoint at the
/// simulation's time, and its gripper command when that changed (`gripper_width_m`: the last one
/// given to the simulation). `sim serve` runs it in real time, `bench pipeline` in lock step.
void step_under_controller(Simulation& sim, ControllerEndpoint& controller, const RobotModel& robot,
                           std::optional<double>& gripper_width_m);
/// A camera model as the policy side has it: CameraInfo's intrinsics (`info`) with the mount
/// from the calibration (ROS has it in tf): the static pose, or the wrist camera's X_EC composed
/// with the arm's pose now (cli_run.cpp).
CameraModel with_extrinsics(const CameraModel& info, const CameraModel& calibrated, const Eigen::Isometry3d& X_BE);

/// `cavla sim eval --transport dds`: each episode served over DDS in this process, with
/// `cavla run` as the policy side in another.
struct DdsEpisodeOptions {
  std::string config = "configs/deploy/sim_dds.yaml";  ///< the deploy config both sides read
  std::string suite;                                   ///< the evaluation's suite (its cameras and robot)
  std::string checkpoint;                              ///< overrides policy.checkpoint when set
  std::string executable;                              ///< the cavla binary for the policy side
  std::string log_dir;  ///< per episode: <task>_trial<k>.jsonl (run's log), .json (its summary), .log
  int domain = -1;      ///< overrides dds.domain when >= 0
  /// Overrides policy.execution when set (`cavla run --execution`).
  std::optional<Execution> execution;
  double startup_timeout_s = 60.0;  ///< for the first trajectory (loading the checkpoint, discovery)
};
EpisodeRunner dds_episode_runner(const DdsEpisodeOptions& options);  // cli_serve.cpp
/// The `execution` key of a deploy config's policy: block (kDefaultExecution when absent);
/// another value is a ConfigError naming the key.
Execution policy_execution(const ConfigNode& policy);  // cli_serve.cpp
/// The deploy config's policy.execution (kDefaultExecution when it has none).
Execution deployed_execution(const std::string& config);  // cli_serve.cpp

// Shared by the bench verbs (cli_waypoints.cpp).
/// Percentile statistics of `v` in the design brief's metric shape (p50, p99, min, max, mean, n).
nlohmann::json stats(std::vector<double> v);
/// The "machine" block of every bench JSON.
nlohmann::json machine_json();

// The trajectory CSV of `cavla waypoints smooth` (cli_waypoints.cpp): t, q1..qN, dq1..dqN,
// ddq1..ddqN, x, y, z, qw, qx, qy, qz, gripper.
void write_trajectory_csv(const std::string& path, const Trajectory& t, int joints);
/// Reads it back for `joint_names`; throws ParseError naming the line, or InvalidArgument.
Trajectory read_trajectory_csv(const std::string& path, const std::vector<std::string>& joint_names);

}  // namespace cavla::cli
