// cavla sim serve --config configs/deploy/sim_dds.yaml [--seconds S]
// The bench as an external DDS controller: ControllerEndpoint drives the simulated arm in real
// time; joint states and camera images go out as a robot's would.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <atomic>
#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <cavla_common/config.hpp>
#include <cavla_common/logging.hpp>
#include <cavla_common/task.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {
namespace {

std::atomic<bool> stop_serving{false};

struct ServeConfig {
  std::string suite, task;
  std::uint64_t seed = 0;
  BridgeOptions bridge;
  double deadline_s = 0.1, start_tolerance_rad = 0.1, state_hz = 100.0, camera_hz = 20.0;
  std::vector<std::string> finger_joints{"panda_finger_joint1", "panda_finger_joint2"};
  Execution execution = kDefaultExecution;  ///< cavla run's policy.execution (what the policy side runs)

  static ServeConfig load(const std::string& path) {
    const ConfigNode root = ConfigNode::load_file(path);
    ServeConfig c;
    c.suite = root.get<std::string>("suite");
    c.task = root.get<std::string>("task");
    c.seed = static_cast<std::uint64_t>(root.get_in<int>("seed", 0, std::numeric_limits<int>::max(), 0));
    c.bridge = bridge_options(root.child("dds"));
    const ConfigNode ctl = root.child("controller");
    c.deadline_s = ctl.get_in<double>("deadline_s", 0.0, 10.0, 0.1);
    c.start_tolerance_rad = ctl.get_in<double>("start_tolerance_rad", 0.0, 3.0, 0.1);
    c.finger_joints = ctl.get<std::vector<std::string>>("finger_joints", c.finger_joints);
    ctl.finish();
    const ConfigNode rates = root.child("rates");
    c.state_hz = rates.get_in<double>("joint_states_hz", 1.0, 1000.0, 100.0);
    c.camera_hz = rates.get_in<double>("cameras_hz", 0.0, 60.0, 20.0);
    rates.finish();
    if (root.has("policy")) {  // cavla run's block: it validates the rest
      c.execution = policy_execution(root.child("policy"));
    }
    root.finish();
    return c;
  }
};

}  // namespace

void step_under_controller(Simulation& sim, ControllerEndpoint& controller, const RobotModel& robot,
                           std::optional<double>& gripper_width_m) {
  const Setpoint s = controller.update(sim.time_s());
  sim.command_setpoint(s.q, s.dq, s.ddq);
  const auto width = controller.gripper_width_m();
  if (width && width != gripper_width_m) {
    const CommandResult r = sim.command_gripper(std::min(*width, robot.gripper_max_width_m()));
    if (!r.ok()) logger()->warn("sim: gripper command: {}", r.message);
    gripper_width_m = width;
  }
  sim.step();
}

namespace {

/// Why serve() returned, and its JSON summary.
struct ServeOutcome {
  nlohmann::json summary;
  bool done = false;  ///< ServeLimits::done said so
};

struct ServeLimits {
  double seconds = 0.0;                                        ///< simulated time; 0: until stop_serving
  std::function<bool(double t_s, std::size_t accepted)> done;  ///< asked at every camera frame
  std::function<void(int frame, const std::map<std::string, RgbdFrame>&)> on_frames;  ///< each published set
};

/// The bench as a DDS controller, in real time: trajectories and gripper commands in through
/// ControllerEndpoint, joint states and camera frames out.
ServeOutcome serve_bench(Simulation& sim, const BenchSetup& setup, const ServeConfig& c, const ServeLimits& limits) {
  Participant participant(c.bridge);
  ControllerOptions o = controller_options(setup.robot);
  o.finger_joint_names = c.finger_joints;
  o.rate_hz = 1.0 / sim.timestep_s();
  o.deadline_s = c.deadline_s;
  o.start_tolerance_rad = c.start_tolerance_rad;
  ControllerEndpoint controller(participant, o, sim.robot_state().q);
  std::vector<std::unique_ptr<CameraPublisher>> cameras;
  if (c.camera_hz > 0.0) {
    for (const CameraModel& cam : setup.cameras)
      cameras.push_back(std::make_unique<CameraPublisher>(participant, cam.name));
  }
  logger()->info("sim serve: task {} (seed {}) on domain {}; {} Hz physics", c.task, c.seed, c.bridge.domain_id,
                 o.rate_hz);
  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  const double dt = sim.timestep_s();
  const double t0 = sim.time_s();
  double next_state = t0, next_camera = t0;
  std::optional<double> gripper;
  long late_steps = 0, steps = 0;
  int frames = 0;
  ServeOutcome out;
  while (!stop_serving && (limits.seconds <= 0.0 || sim.time_s() - t0 < limits.seconds)) {
    const double t = sim.time_s();
    step_under_controller(sim, controller, setup.robot, gripper);
    ++steps;
    if (t >= next_state) {
      controller.publish_state(sim.robot_state());
      next_state += 1.0 / c.state_hz;
    }
    if (!cameras.empty() && t >= next_camera) {
      std::map<std::string, RgbdFrame> published;
      for (std::size_t i = 0; i < cameras.size(); ++i) {
        const CameraModel& cam = setup.cameras[i];
        RgbdFrame f = sim.render(cam.name, cam.width, cam.height);
        f.stamp_s = t;
        cameras[i]->publish(f, sim.camera_model(cam.name, cam.width, cam.height));
        if (limits.on_frames) published[cam.name] = std::move(f);
      }
      if (limits.on_frames) limits.on_frames(frames, published);
      ++frames;
      next_camera += 1.0 / c.camera_hz;
      if (limits.done && limits.done(t, controller.accepted())) {
        out.done = true;
        break;
      }
    }
    // Real time: the controller's deadlines are wall-clock deadlines.
    const auto due = start + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(t - t0 + dt));
    if (clock::now() > due + std::chrono::milliseconds(5)) ++late_steps;
    std::this_thread::sleep_until(due);
  }
  controller.update(sim.time_s());
  const RobotState final_state = sim.robot_state();
  nlohmann::json events = nlohmann::json::array();
  for (const ControllerEvent& e : controller.events()) {
    events.push_back({{"t_s", e.t_s}, {"what", e.what}, {"cause", e.cause}});
  }
  out.summary = {{"simulated_s", sim.time_s() - t0},
                 {"steps", steps},
                 {"late_steps", late_steps},
                 {"accepted", controller.accepted()},
                 {"refused", controller.refused()},
                 {"final_q", std::vector<double>(final_state.q.data(), final_state.q.data() + final_state.q.size())},
                 {"events", events}};
  return out;
}

/// A child process with its stdout and stderr in files (the policy side of a DDS episode).
class Child {
 public:
  Child(const std::vector<std::string>& args, const std::string& out_path, const std::string& err_path) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> argv;
    for (const std::string& s : args) argv.push_back(const_cast<char*>(s.c_str()));
    argv.push_back(nullptr);
    const int rc = posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw Error("cannot start '" + args[0] + "': " + std::strerror(rc));
  }
  ~Child() { stop(); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  /// Whether it has exited (reaped), without waiting.
  bool exited() {
    if (pid_ > 0 && ::waitpid(pid_, &status_, WNOHANG) == pid_) pid_ = -1;
    return pid_ <= 0;
  }
  /// SIGINT (cavla run ends with a hold and its summary), then SIGKILL after `grace_s`.
  void stop(double grace_s = 10.0) {
    if (exited()) return;
    ::kill(pid_, SIGINT);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
    while (!exited() && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!exited()) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &status_, 0);
      pid_ = -1;
    }
  }
  int exit_code() const { return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1; }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
};

}  // namespace

Execution policy_execution(const ConfigNode& policy) {
  const std::string e = policy.get<std::string>("execution", to_string(kDefaultExecution));
  try {
    return parse_execution(e);
  } catch (const InvalidArgument&) {
    policy.fail("execution", "expected closed_loop, ensembled or open_loop, got '" + e + "'");
  }
}

Execution deployed_execution(const std::string& config) { return ServeConfig::load(config).execution; }

EpisodeRunner dds_episode_runner(const DdsEpisodeOptions& o) {
  ServeConfig base = ServeConfig::load(o.config);
  if (o.domain >= 0) base.bridge.domain_id = o.domain;
  base.bridge.participant_name = "cavla_sim_eval";
  if (base.camera_hz <= 0.0) throw ConfigError(o.config + ": rates.cameras_hz is 0; the policy needs images");
  auto setup = std::make_shared<const BenchSetup>(BenchSetup::load(Suite::load(o.suite)));
  fs::create_directories(o.log_dir);
  return [=](Simulation& sim, const TaskSpec& task, const std::string& task_id, int trial, const RolloutOptions& ro,
             const FrameCallback& on_frames) {
    ServeConfig c = base;
    c.task = task_id;
    const std::string stem = (fs::path(o.log_dir) / (task_id + "_trial" + std::to_string(trial))).string();
    const double budget_s = ro.max_steps * ro.control_period_s;
    std::vector<std::string> args = {
        o.executable, "run",           "--config",  o.config,
        "--task",     task_id,         "--domain",  std::to_string(c.bridge.domain_id),
        "--log",      stem + ".jsonl", "--seconds", std::to_string(budget_s + o.startup_timeout_s + 5.0)};
    if (!o.checkpoint.empty()) args.insert(args.end(), {"--checkpoint", o.checkpoint});
    if (o.execution) args.insert(args.end(), {"--execution", to_string(*o.execution)});
    Child child(args, stem + ".json", stem + ".log");
    RolloutResult r;
    std::optional<double> first;  // simulated time of the first accepted trajectory: the budget starts
    bool exited = false;
    GoalProgress progress(sim, task);
    ServeLimits limits;
    limits.seconds = budget_s + o.startup_timeout_s;
    if (on_frames)
      limits.on_frames = [&](int frame, const std::map<std::string, RgbdFrame>& f) { on_frames(frame, f); };
    limits.done = [&](double t, std::size_t accepted) {
      if (!first && accepted > 0) first = t;
      if (child.exited()) return exited = true;
      progress.observe(sim);
      bool done = false;
      if (!first) {
        done = t > o.startup_timeout_s;
      } else {
        r.steps = static_cast<int>((t - *first) / ro.control_period_s);
        r.goals = sim.evaluate_goals(task);
        r.success = r.goals.success;
        done = r.success || r.steps >= ro.max_steps;
      }
      if (done) child.stop();  // while the controller still listens: its final hold lands
      return done;
    };
    const ServeOutcome served = serve_bench(sim, *setup, c, limits);
    child.stop();
    r.refused_commands = served.summary.at("refused").get<int>();
    if (r.success) return r;
    if (exited) {
      r.failure = "the policy side (cavla run) exited with code " + std::to_string(child.exit_code()) + ": see " +
                  stem + ".log";
    } else if (!first) {
      r.failure =
          "no trajectory from cavla run within " + std::to_string(o.startup_timeout_s) + " s: see " + stem + ".log";
    } else {
      // The holds are the policy side's: its log counts them.
      r.failure = progress.out_of_steps(ro.max_steps, r.goals, std::nullopt);
    }
    return r;
  };
}

BridgeOptions bridge_options(const ConfigNode& dds) {
  BridgeOptions b;
  b.domain_id = dds.get_in<int>("domain", 0, 232, 0);
  b.transport = transport_from_string(dds.get<std::string>("transport", "profile"));
  b.profiles_path = dds.get<std::string>("profiles", "configs/dds/profiles.xml");
  dds.finish();
  return b;
}

ControllerOptions controller_options(const RobotModel& robot) {
  ControllerOptions o;
  const Limits& limits = robot.limits();
  o.joint_names = robot.joint_names();
  o.q_min_rad = limits.position_min_rad;
  o.q_max_rad = limits.position_max_rad;
  o.dq_max_rad_s = limits.velocity_rad_s;
  o.ddq_max_rad_s2 = limits.acceleration_rad_s2;
  return o;
}

void add_sim_serve_verb(CLI::App& sim) {
  struct Args {
    std::string config = "configs/deploy/sim_dds.yaml", secure, identity = "controller", task;
    double seconds = 0.0;
    int domain = -1, seed = -1;
    double deadline_s = -1.0;
  };
  auto a = std::make_shared<Args>();
  CLI::App* serve = sim.add_subcommand(
      "serve",
      "Run the bench as an external controller over DDS, in real time: trajectories in on\n"
      "rt/cavla/joint_trajectory (validated, interpolated quintically, stopped within the limits when\n"
      "they go stale), gripper commands on rt/cavla/gripper_command; joint states and both cameras'\n"
      "images and camera info out. Ctrl-C (or --seconds) stops it and prints a JSON summary.");
  serve->add_option("--config", a->config, "Deploy config")->capture_default_str()->check(CLI::ExistingFile);
  serve->add_option("--seconds", a->seconds, "Stop after this long (0: until Ctrl-C)")->capture_default_str();
  serve->add_option("--domain", a->domain, "Override the config's DDS domain")->check(CLI::Range(0, 232));
  serve->add_option("--task", a->task, "Override the config's task id");
  serve->add_option("--seed", a->seed, "Override the config's placement seed")->check(CLI::NonNegativeNumber);
  serve
      ->add_option("--deadline", a->deadline_s,
                   "Override the controller's deadline (s; 0: a trajectory runs to its end without updates, "
                   "as for one-off `cavla bridge send-trajectory`)")
      ->check(CLI::Range(0.0, 10.0));
  serve->add_option("--secure", a->secure, "DDS Security directory (scripts/make_dds_certs.sh)");
  serve->add_option("--identity", a->identity, "Certificate name in --secure")->capture_default_str();
  serve->callback([a] {
    ServeConfig c = ServeConfig::load(a->config);
    if (a->domain >= 0) c.bridge.domain_id = a->domain;
    if (a->deadline_s >= 0.0) c.deadline_s = a->deadline_s;
    if (!a->task.empty()) c.task = a->task;
    if (a->seed >= 0) c.seed = static_cast<std::uint64_t>(a->seed);
    if (!a->secure.empty()) c.bridge.security = SecurityFiles::from_directory(a->secure, a->identity);
    c.bridge.participant_name = "cavla_sim_serve";
    const Suite suite = Suite::load(c.suite);
    const TaskSpec task = load_bddl(suite.task(c.task).bddl_path);
    const BenchSetup setup = BenchSetup::load(suite);
    auto simulation = make_simulation(setup, task, c.seed, c.camera_hz > 0.0);

    std::signal(SIGINT, [](int) { stop_serving = true; });
    std::signal(SIGTERM, [](int) { stop_serving = true; });
    ServeLimits limits;
    limits.seconds = a->seconds;
    std::cout << serve_bench(*simulation, setup, c, limits).summary.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
