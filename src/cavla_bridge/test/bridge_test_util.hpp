#pragma once
// Shared by the bridge's tests: the Panda's limits and a participant on this test run's domain.
#include <unistd.h>

#include <cavla_bridge/controller.hpp>
#include <string>

namespace cavla::test {

inline Eigen::VectorXd home() {
  Eigen::VectorXd q(7);
  q << 0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785;
  return q;
}

inline ControllerOptions panda_options() {
  ControllerOptions o;
  for (int j = 1; j <= 7; ++j) o.joint_names.push_back("panda_joint" + std::to_string(j));
  o.q_min_rad.resize(7);
  o.q_max_rad.resize(7);
  o.dq_max_rad_s.resize(7);
  o.ddq_max_rad_s2.resize(7);
  o.q_min_rad << -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973;
  o.q_max_rad << 2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973;
  o.dq_max_rad_s << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61;
  o.ddq_max_rad_s2 << 15, 7.5, 10, 12.5, 15, 20, 20;
  return o;
}

/// The arm resting at home: `samples` samples 0.5 s apart, zero velocity and acceleration.
inline Trajectory at_home(std::size_t samples = 1) {
  Trajectory t;
  t.joint_names = panda_options().joint_names;
  for (std::size_t k = 0; k < samples; ++k) {
    TrajectorySample x;
    x.t_s = 0.5 * static_cast<double>(k);
    x.q = home();
    x.dq = x.ddq = Eigen::VectorXd::Zero(7);
    t.samples.push_back(x);
  }
  return t;
}

/// A domain of this process's own (tests may run beside other DDS traffic).
inline int test_domain() { return 20 + static_cast<int>(::getpid() % 200); }

inline BridgeOptions bridge_options(const std::string& name) {
  BridgeOptions b;
  b.domain_id = test_domain();
  b.profiles_path = CAVLA_CONFIG_DIR "/dds/profiles.xml";
  b.participant_name = name;
  return b;
}

}  // namespace cavla::test
