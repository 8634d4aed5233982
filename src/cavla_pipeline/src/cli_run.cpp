// cavla run --config configs/deploy/<...>.yaml [--seconds S] [--checkpoint P] [--log F]
// The deployed policy-to-trajectory loop over DDS: joint states and RGB-D frames in, validated
// joint trajectories and gripper commands out, holds when an input is stale or a trajectory is
// refused. The controller is whatever serves the DDS contract: `cavla sim serve`, ros2_control.
#include <atomic>
#include <cavla_bridge/endpoints.hpp>
#include <cavla_common/config.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_common/logging.hpp>
#include <cavla_common/task.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <thread>

#include "chunk_execution.hpp"
#include "cli.hpp"
#include "learned_policy.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {
namespace {

std::atomic<bool> stop_running{false};

/// The deploy config's `policy:` block, with the suite, task and DDS keys `sim serve` reads too.
struct RunConfig {
  std::string suite, task, checkpoint, lexicon = "configs/lexicon.yaml", log = "runs/run/log.jsonl";
  BridgeOptions bridge;
  std::vector<std::string> finger_joints{"panda_finger_joint1", "panda_finger_joint2"};
  double rate_hz = 20.0;
  double state_deadline_s = 0.1;   ///< older joint states: hold (the bridge's watchdog)
  double frame_deadline_s = 0.3;   ///< no new frame of a camera for this long: hold
  double startup_timeout_s = 5.0;  ///< a camera that never published by then: hold, and name it
  /// libtorch's intra-op threads; 0 leaves its default (one per core). On a machine the
  /// controller or simulator shares, fewer threads than cores avoid preempting each other.
  int threads = 0;
  Execution execution = kDefaultExecution;  ///< when a step plans, and whether chunks are blended

  static RunConfig load(const std::string& path) {
    const ConfigNode root = ConfigNode::load_file(path);
    RunConfig c;
    c.suite = root.get<std::string>("suite");
    c.task = root.get<std::string>("task");
    (void)root.get_in<int>("seed", 0, std::numeric_limits<int>::max(), 0);  // the bench's, not ours
    c.bridge = bridge_options(root.child("dds"));
    if (root.has("controller")) (void)root.child("controller");  // sim serve's blocks
    if (root.has("rates")) (void)root.child("rates");
    if (!root.has("policy")) root.fail("policy", "cavla run needs a policy: block (checkpoint, rate_hz, ...)");
    const ConfigNode p = root.child("policy");
    c.checkpoint = p.get<std::string>("checkpoint");
    c.lexicon = p.get<std::string>("lexicon", c.lexicon);
    c.log = p.get<std::string>("log", c.log);
    c.rate_hz = p.get_in<double>("rate_hz", 0.1, 1000.0, c.rate_hz);
    c.state_deadline_s = p.get_in<double>("state_deadline_s", 1e-3, 10.0, c.state_deadline_s);
    c.frame_deadline_s = p.get_in<double>("frame_deadline_s", 1e-3, 10.0, c.frame_deadline_s);
    c.startup_timeout_s = p.get_in<double>("startup_timeout_s", 0.0, 600.0, c.startup_timeout_s);
    c.finger_joints = p.get<std::vector<std::string>>("finger_joints", c.finger_joints);
    c.threads = p.get_in<int>("threads", 0, 256, c.threads);
    c.execution = policy_execution(p);
    p.finish();
    root.finish();
    if (!fs::exists(c.checkpoint)) {
      throw ConfigError(path + ": policy.checkpoint '" + c.checkpoint + "' does not exist");
    }
    return c;
  }
};

}  // namespace

CameraModel with_extrinsics(const CameraModel& info, const CameraModel& calibrated, const Eigen::Isometry3d& X_BE) {
  CameraModel m = info;
  m.X_EC = calibrated.X_EC;
  m.X_BC = calibrated.X_EC ? X_BE * *calibrated.X_EC : calibrated.X_BC;
  m.depth_min_m = calibrated.depth_min_m;
  m.depth_max_m = calibrated.depth_max_m;
  return m;
}

void add_run_verb(CLI::App& app) {
  struct Args {
    std::string config = "configs/deploy/sim_dds.yaml", checkpoint, log, task, execution;
    double seconds = 0.0;
    int domain = -1;
  };
  auto a = std::make_shared<Args>();
  CLI::App* run =
      app.add_subcommand("run",
                         "The deployed policy-to-trajectory loop over DDS. Once per task: the narrative, the entities\n"
                         "and the ROI tracker, then the entities' detection on the first frames (a period of its own,\n"
                         "status \"detected\" in the log, detect_ms in the summary). Every step (policy.rate_hz): the\n"
                         "latest joint state (rt/joint_states) and each camera's RGB-D frame\n"
                         "(rt/<camera>/color/image_raw, depth/image_raw, camera_info), the tracked ROI, the policy's\n"
                         "chunk, Ipopt smoothing from the measured state, validation, then rt/cavla/joint_trajectory\n"
                         "and rt/cavla/gripper_command. A stale input or a refused trajectory publishes a hold\n"
                         "instead. Each step is a JSON line in policy.log; Ctrl-C ends with a hold and prints a JSON\n"
                         "summary. The open hand standing still for 2 s while the chunks go out (the policy at a\n"
                         "fixed point of its own) is a warning and \"stalled\" in the log; it does not stop the loop.");
  run->add_option("--config", a->config, "Deploy config")->capture_default_str()->check(CLI::ExistingFile);
  run->add_option("--checkpoint", a->checkpoint, "Override policy.checkpoint")->check(CLI::ExistingPath);
  run->add_option("--log", a->log, "Override policy.log (JSON lines)");
  run->add_option("--task", a->task, "Override the config's task id");
  run->add_option("--seconds", a->seconds, "Stop after this long (0: until Ctrl-C)")->capture_default_str();
  run->add_option("--domain", a->domain, "Override the config's DDS domain")->check(CLI::Range(0, 232));
  run->add_option("--execution", a->execution,
                  "Override policy.execution: closed_loop (replan every step), ensembled (replan every step, "
                  "blending each chunk with the earlier ones) or open_loop (run each chunk to its end, the "
                  "paper's way)")
      ->check(CLI::IsMember({"closed_loop", "ensembled", "open_loop"}));
  run->callback([a] {
    RunConfig c = RunConfig::load(a->config);
    if (!a->checkpoint.empty()) c.checkpoint = a->checkpoint;
    if (!a->log.empty()) c.log = a->log;
    if (!a->task.empty()) c.task = a->task;
    if (a->domain >= 0) c.bridge.domain_id = a->domain;
    if (!a->execution.empty()) c.execution = parse_execution(a->execution, "--execution");
    c.bridge.participant_name = "cavla_run";
    const Suite suite = Suite::load(c.suite);
    const TaskSpec task = load_bddl(suite.task(c.task).bddl_path);
    const BenchSetup setup = BenchSetup::load(suite);
    const RobotModel& robot = setup.robot;
    if (c.threads > 0) CavlaPolicy::set_threads(c.threads);
    PolicyStep step(robot, c.checkpoint, suite.catalog_path, c.lexicon, 1.0 / c.rate_hz, c.execution);
    step.reset(task);
    const ModelOptions& model = step.policy().info().model;
    auto calibration = [&](const std::string& cam) -> const CameraModel& {
      for (const CameraModel& m : setup.cameras) {
        if (m.name == cam) return m;
      }
      throw ConfigError("the model reads camera '" + cam + "', which the suite's camera config lacks");
    };
    for (const std::string& cam : model.cameras) (void)calibration(cam);

    Participant participant(c.bridge);
    PolicyLink link(participant, c.state_deadline_s);
    std::map<std::string, std::unique_ptr<CameraSubscriber>> cameras;
    for (const std::string& cam : model.cameras) cameras[cam] = std::make_unique<CameraSubscriber>(participant, cam);
    if (!fs::path(c.log).parent_path().empty()) fs::create_directories(fs::path(c.log).parent_path());
    std::ofstream log(c.log);
    if (!log) throw Error("cannot write the log '" + c.log + "'");
    logger()->info("run: task '{}' with {} on domain {}, {} Hz, {}", task.language, c.checkpoint, c.bridge.domain_id,
                   c.rate_hz, to_string(c.execution));
    std::signal(SIGINT, [](int) { stop_running = true; });
    std::signal(SIGTERM, [](int) { stop_running = true; });

    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / c.rate_hz));
    auto since = [&](clock::time_point t) { return std::chrono::duration<double>(clock::now() - t).count(); };
    std::map<std::string, double> last_stamp;
    std::map<std::string, clock::time_point> last_new;
    std::map<std::string, long> held_for;
    std::map<std::string, std::vector<double>> stage_ms;
    long steps = 0, sent = 0, holds = 0, kept = 0, followed = 0, stalls = 0;
    bool detected = false;            // the entities, once, on the first frames
    std::optional<double> detect_ms;  // that detection's time
    ChunkExecution execution(c.execution, 1.0 / c.rate_hz);
    auto next = start;
    while (!stop_running && (a->seconds <= 0.0 || since(start) < a->seconds)) {
      std::this_thread::sleep_until(next);
      next += period;
      const auto t_step = clock::now();
      const double t = since(start);
      nlohmann::json line = {{"t_s", t}, {"step", steps++}};
      auto hold = [&](const std::string& reason) {
        step.held();
        execution.held();
        const SendStatus s = link.hold(robot.joint_names(), reason);
        line["status"] = to_string(s);
        line["reason"] = reason;
        ++holds;
        ++held_for[reason.substr(0, reason.find(':'))];
      };
      auto not_sent = [&](SendStatus s) {  // the link held instead (it says why)
        step.held();
        execution.held();
        line["reason"] = link.last_reason();
        ++holds;
        ++held_for[to_string(s)];
      };
      const std::optional<RobotState> state = link.state().latest_arm(robot.joint_names(), c.finger_joints);
      if (!state || link.state().age_s() > c.state_deadline_s) {
        hold(state ? "stale state: rt/joint_states is " + std::to_string(link.state().age_s()) + " s old"
                   : "no state: nothing on rt/joint_states yet");
        log << line.dump() << std::endl;  // flushed: a crash loses no step
        continue;
      }
      PolicyInput in;
      in.robot = *state;
      in.robot.X_BE = robot.forward_kinematics(in.robot.q);  // once: the pose and the wrist camera's mount
      std::string missing;
      for (const auto& [cam, sub] : cameras) {
        std::optional<RgbdFrame> f = sub->latest();
        const std::optional<CameraModel> m = sub->camera_model();
        if (!f || !m) {
          if (t > c.startup_timeout_s)
            missing = "no frames: nothing on rt/" + Topics::color_image(cam) + " after " +
                      std::to_string(c.startup_timeout_s) + " s";
          else
            missing = "waiting: for the first frame on rt/" + Topics::color_image(cam);
          break;
        }
        if (!last_stamp.count(cam) || f->stamp_s != last_stamp[cam]) {
          last_stamp[cam] = f->stamp_s;
          last_new[cam] = clock::now();
        } else if (since(last_new[cam]) > c.frame_deadline_s) {
          missing = "stale frames: no new frame on rt/" + Topics::color_image(cam) + " for " +
                    std::to_string(since(last_new[cam])) + " s";
          break;
        }
        in.frames[cam] = std::move(*f);
        in.cameras[cam] = with_extrinsics(*m, calibration(cam), in.robot.X_BE);
      }
      if (!missing.empty()) {
        hold(missing);
        log << line.dump() << std::endl;  // flushed: a crash loses no step
        continue;
      }
      if (!detected) {
        // Once per task, as the narrative: the first frames' detection takes this period, so
        // that no step's does (the next step is the first, and tracks).
        detected = true;
        detect_ms = step.detect(in);
        if (*detect_ms > 0.0) {
          line["status"] = "detected";
          line["detect_ms"] = *detect_ms;
          log << line.dump() << std::endl;
          continue;
        }
      }
      // A step that sends nothing new sends the running trajectory again with its stamp: the
      // controller skips what has run, so the motion is the same, and its watchdog
      // (controller.deadline_s, two steps by default) sees the loop alive. `status` on success.
      auto resend = [&](const std::string& status) {
        const Trajectory* running = execution.running(in.robot.stamp_s);
        if (!running) return;  // it ended: the controller stops at its last sample
        const SendStatus s = link.send(*running, kTrajectoryStride, execution.running_stamp_s());
        line["status"] = s == SendStatus::kSent ? status : to_string(s);
        if (s != SendStatus::kSent) not_sent(s);
      };
      if (!execution.plans(in.robot.stamp_s)) {  // open loop: the running chunk first
        resend("executing");
        log << line.dump() << std::endl;  // flushed: a crash loses no step
        continue;
      }
      const double frames_ms = std::chrono::duration<double, std::milli>(clock::now() - t_step).count();
      StepCommand cmd = step.step(in, true, t_step);  // its trajectory moves into `execution` once sent
      const auto t_publish = clock::now();
      if (cmd.trajectory) {
        // Stamped with the state it starts from: the controller skips the step's own latency.
        const SendStatus s = link.send(*cmd.trajectory, kTrajectoryStride, in.robot.stamp_s);
        if (s == SendStatus::kSent) link.send_gripper(cmd.gripper_width_m);
        line["status"] = to_string(s);
        if (s == SendStatus::kSent) {
          ++sent;
          execution.sent(std::move(*cmd.trajectory), in.robot.stamp_s);
        } else {
          not_sent(s);
        }
      } else if (cmd.keep_running) {
        line["status"] = "kept_running";  // the trajectory sent last goes on; not a hold
        line["reason"] = cmd.refusal;
        ++kept;
        resend("kept_running");
      } else {
        hold("refused: " + cmd.refusal);
      }
      const double publish_ms = std::chrono::duration<double, std::milli>(clock::now() - t_publish).count();
      const std::map<std::string, double> stages = {
          {"frames_in", frames_ms},
          {"roi", cmd.times.roi_ms},
          {"depth", cmd.times.depth_ms},
          {"network", cmd.times.network_ms},
          {"reach", cmd.times.reach_ms},
          {"smooth", cmd.times.smooth_ms},
          {"validate", cmd.times.validate_ms},
          {"publish", publish_ms},
          {"loop_step", std::chrono::duration<double, std::milli>(clock::now() - t_step).count()}};
      for (const auto& [name, ms] : stages) {
        line["ms"][name] = ms;
        stage_ms[name].push_back(ms);
      }
      if (cmd.reach) line["reach"] = to_string(*cmd.reach);
      line["gripper_width_m"] = cmd.gripper_width_m;
      line["subtask"] = cmd.subtask;
      line["time_scale"] = cmd.time_scale;
      line["solver_iterations"] = cmd.solver_iterations;
      if (cmd.clamped_waypoints > 0) line["clamped_waypoints"] = cmd.clamped_waypoints;
      if (cmd.floor_raise_m > 0.0) line["floor_raise_m"] = cmd.floor_raise_m;
      if (cmd.still_s && *cmd.still_s > 0.0) line["still_s"] = *cmd.still_s;
      if (cmd.stall_began) {
        // The loop goes on (the policy may yet move off), but the operator should know.
        line["stalled"] = true;
        ++stalls;
        logger()->warn(
            "run: stalled at t = {:.1f} s: the open hand has stood still for {:.1f} s while the policy's "
            "chunks went out (still_s in {})",
            t, cmd.still_s.value_or(0.0), c.log);
      }
      if (cmd.followed_targets) {  // smoothing timed out: the targets' spline, no solver
        line["followed_targets"] = true;
        ++followed;
      }
      log << line.dump() << std::endl;  // flushed: a crash loses no step
    }
    // A clean end: the arm holds where it is.
    const SendStatus final_hold = link.hold(robot.joint_names(), "shutdown");
    log.flush();
    nlohmann::json latency;
    for (const auto& [name, v] : stage_ms) latency[name + "_ms"] = stats(v);
    std::cout << nlohmann::json{{"steps", steps},
                                {"sent", sent},
                                {"holds", holds},
                                {"kept_running", kept},
                                {"followed_targets", followed},
                                {"stalls", stalls},
                                {"holds_by_reason", held_for},
                                {"detect_ms", detect_ms ? nlohmann::json(*detect_ms) : nlohmann::json()},
                                {"superseded_commands", link.superseded()},
                                {"final", to_string(final_hold)},
                                {"log", c.log},
                                {"latency", latency}}
                     .dump(2)
              << "\n";
  });
}

}  // namespace cavla::cli
