// cavla sim serve --config configs/deploy/sim_dds.yaml [--seconds S]
// The bench as an external DDS controller: ControllerEndpoint drives the simulated arm in real
// time; joint states and camera images go out as a robot's would.
#include <atomic>
#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <cavla_common/config.hpp>
#include <cavla_common/logging.hpp>
#include <cavla_common/task.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <csignal>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli.hpp"

namespace cavla::cli {
namespace {

std::atomic<bool> stop_serving{false};

struct ServeConfig {
  std::string suite, task;
  std::uint64_t seed = 0;
  BridgeOptions bridge;
  double deadline_s = 0.1, start_tolerance_rad = 0.1, state_hz = 100.0, camera_hz = 20.0;
  std::vector<std::string> finger_joints{"panda_finger_joint1", "panda_finger_joint2"};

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
    if (root.has("policy")) (void)root.child("policy");  // cavla run's block
    root.finish();
    return c;
  }
};

}  // namespace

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
    std::string config = "configs/deploy/sim_dds.yaml", secure, identity = "controller";
    double seconds = 0.0;
    int domain = -1;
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
    if (!a->secure.empty()) c.bridge.security = SecurityFiles::from_directory(a->secure, a->identity);
    c.bridge.participant_name = "cavla_sim_serve";
    const Suite suite = Suite::load(c.suite);
    const TaskSpec task = load_bddl(suite.task(c.task).bddl_path);
    const BenchSetup setup = BenchSetup::load(suite);
    auto simulation = make_simulation(setup, task, c.seed, c.camera_hz > 0.0);

    Participant participant(c.bridge);
    ControllerOptions o = controller_options(setup.robot);
    o.finger_joint_names = c.finger_joints;
    o.rate_hz = 1.0 / simulation->timestep_s();
    o.deadline_s = c.deadline_s;
    o.start_tolerance_rad = c.start_tolerance_rad;
    ControllerEndpoint controller(participant, o, simulation->robot_state().q);
    std::vector<std::unique_ptr<CameraPublisher>> cameras;
    if (c.camera_hz > 0.0) {
      for (const CameraModel& cam : setup.cameras)
        cameras.push_back(std::make_unique<CameraPublisher>(participant, cam.name));
    }
    logger()->info("sim serve: task {} (seed {}) on domain {}; {} Hz physics", c.task, c.seed, c.bridge.domain_id,
                   o.rate_hz);
    std::signal(SIGINT, [](int) { stop_serving = true; });
    std::signal(SIGTERM, [](int) { stop_serving = true; });

    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    const double dt = simulation->timestep_s();
    double next_state = 0.0, next_camera = 0.0;
    std::optional<double> gripper;
    long late_steps = 0, steps = 0;
    while (!stop_serving && (a->seconds <= 0.0 || simulation->time_s() < a->seconds)) {
      const double t = simulation->time_s();
      const Setpoint s = controller.update(t);
      simulation->command_setpoint(s.q, s.dq, s.ddq);
      const auto width = controller.gripper_width_m();
      if (width && width != gripper) {
        const CommandResult r = simulation->command_gripper(std::min(*width, setup.robot.gripper_max_width_m()));
        if (!r.ok()) logger()->warn("sim serve: {}", r.message);
        gripper = width;
      }
      simulation->step();
      ++steps;
      if (t >= next_state) {
        controller.publish_state(simulation->robot_state());
        next_state += 1.0 / c.state_hz;
      }
      if (!cameras.empty() && t >= next_camera) {
        for (std::size_t i = 0; i < cameras.size(); ++i) {
          const CameraModel& cam = setup.cameras[i];
          RgbdFrame f = simulation->render(cam.name, cam.width, cam.height);
          f.stamp_s = t;
          cameras[i]->publish(f, simulation->camera_model(cam.name, cam.width, cam.height));
        }
        next_camera += 1.0 / c.camera_hz;
      }
      // Real time: the controller's deadlines are wall-clock deadlines.
      const auto due = start + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(t + dt));
      if (clock::now() > due + std::chrono::milliseconds(5)) ++late_steps;
      std::this_thread::sleep_until(due);
    }
    controller.update(simulation->time_s());
    const RobotState final_state = simulation->robot_state();
    nlohmann::json events = nlohmann::json::array();
    for (const ControllerEvent& e : controller.events()) {
      events.push_back({{"t_s", e.t_s}, {"what", e.what}, {"cause", e.cause}});
    }
    std::cout << nlohmann::json{{"simulated_s", simulation->time_s()},
                                {"steps", steps},
                                {"late_steps", late_steps},
                                {"accepted", controller.accepted()},
                                {"refused", controller.refused()},
                                {"final_q", std::vector<double>(final_state.q.data(),
                                                                final_state.q.data() + final_state.q.size())},
                                {"events", events}}
                     .dump(2)
              << "\n";
  });
}

}  // namespace cavla::cli
