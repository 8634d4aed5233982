// A kinematic controller over DDS: takes trajectories on rt/cavla/joint_trajectory, integrates
// them exactly (the setpoint is the state), publishes rt/joint_states, and stops and holds when
// input goes stale. Send it a trajectory with `cavla bridge send-trajectory`.
//
//   cavla_bridge_01_controller_endpoint [--domain D] [--seconds S] [--deadline S]
#include <cavla_bridge/controller.hpp>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <thread>

int main(int argc, char** argv) {
  cavla::BridgeOptions bridge;
  bridge.profiles_path = CAVLA_CONFIG_DIR "/dds/profiles.xml";
  double seconds = 10.0, deadline = 0.0;  // 0: a trajectory runs to its end without updates
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--domain")
      bridge.domain_id = std::atoi(argv[i + 1]);
    else if (flag == "--seconds")
      seconds = std::atof(argv[i + 1]);
    else if (flag == "--deadline")
      deadline = std::atof(argv[i + 1]);
    else {
      std::cerr << "unknown option " << flag << "\n";
      return 2;
    }
  }
  cavla::Participant participant(bridge);
  cavla::ControllerOptions options;  // the Panda's limits
  for (int j = 1; j <= 7; ++j) options.joint_names.push_back("panda_joint" + std::to_string(j));
  options.q_min_rad.resize(7);
  options.q_max_rad.resize(7);
  options.q_min_rad << -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973;
  options.q_max_rad << 2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973;
  options.dq_max_rad_s.resize(7);
  options.dq_max_rad_s << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61;
  options.ddq_max_rad_s2.resize(7);
  options.ddq_max_rad_s2 << 15, 7.5, 10, 12.5, 15, 20, 20;
  options.deadline_s = deadline;
  Eigen::VectorXd q0(7);
  q0 << 0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785;
  cavla::ControllerEndpoint controller(participant, options, q0);
  std::cout << "controller on domain " << bridge.domain_id << " for " << seconds << " s\n" << std::flush;

  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  auto next = start;
  for (long tick = 0;; ++tick) {
    const double now = std::chrono::duration<double>(clock::now() - start).count();
    if (now > seconds) break;
    const cavla::Setpoint s = controller.update(now);
    if (tick % 10 == 0) {  // joint states at 100 Hz
      cavla::RobotState state;
      state.stamp_s = now;
      state.q = s.q;
      state.dq = s.dq;
      controller.publish_state(state);
    }
    next += std::chrono::milliseconds(1);
    std::this_thread::sleep_until(next);
  }
  std::cout << controller.accepted() << " trajectories accepted, " << controller.refused() << " refused\n";
  for (const auto& e : controller.events()) std::cout << e.t_s << " s  " << e.what << ": " << e.cause << "\n";
  return 0;
}
