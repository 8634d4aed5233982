#pragma once
// Shared by the bench's tests: the robot, catalog and cameras of the default configs, and small
// scenes built from BDDL text.
#include <cavla_common/config.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/scene.hpp>
#include <cavla_sim/simulation.hpp>
#include <cmath>
#include <string>

namespace cavla::test {

inline const std::string kConfig = CAVLA_CONFIG_DIR;
inline const std::string kTestData = CAVLA_TEST_DATA_DIR;

/// The default setup with the cameras shrunk to `size` px, so that rendering tests stay fast.
inline const BenchSetup& setup(int size = 32) {
  static const BenchSetup full{RobotModel::load(kConfig + "/robots/panda.yaml"),
                               Catalog::load(kConfig + "/sim/objects.yaml"),
                               load_cameras(kConfig + "/cameras/tabletop.yaml")};
  static std::map<int, BenchSetup> by_size;
  auto it = by_size.find(size);
  if (it == by_size.end()) {
    BenchSetup s = full;
    for (auto& c : s.cameras) c = c.resized(size, size);
    it = by_size.emplace(size, std::move(s)).first;
  }
  return it->second;
}

/// One soda can and a green area on an otherwise empty table; `can_range` and `area_range` are
/// BDDL ranges "x0 y0 x1 y1" in the table frame.
inline std::string can_and_area_task(const std::string& can_range = "0.1 -0.01 0.12 0.01",
                                     const std::string& area_range = "-0.11 -0.21 -0.09 -0.19") {
  return "(define (problem can) (:domain robosuite) (:language Put the soda can in the green area)\n"
         "  (:regions (can_region (:target main_table) (:ranges ((" +
         can_range +
         "))))\n"
         "            (area_region (:target main_table) (:ranges ((" +
         area_range +
         ")))))\n"
         "  (:fixtures main_table - table)\n"
         "  (:objects soda_can_1 - soda_can green_area_1 - green_area)\n"
         "  (:init (On soda_can_1 main_table_can_region) (On green_area_1 main_table_area_region))\n"
         "  (:goal (And (On soda_can_1 green_area_1))))";
}

inline std::unique_ptr<Simulation> simulation(const TaskSpec& task, std::uint64_t seed = 1, bool rendering = false,
                                              int size = 32) {
  return make_simulation(setup(size), task, seed, rendering);
}

/// A rest-to-rest minimum-jerk joint trajectory from q0 by dq over duration_s, at 1 kHz, its
/// samples stamped from t0_s on (legs join when each starts where the last ended).
inline Trajectory min_jerk(const Eigen::VectorXd& q0, const Eigen::VectorXd& dq, double duration_s, double t0_s = 0.0) {
  Trajectory t;
  t.joint_names = setup().robot.joint_names();
  const int n = static_cast<int>(std::lround(duration_s / 0.001));
  for (int k = 0; k <= n; ++k) {
    const double s = static_cast<double>(k) / n, T = duration_s;
    TrajectorySample p;
    p.t_s = t0_s + k * 0.001;
    p.q = q0 + s * s * s * (10 - 15 * s + 6 * s * s) * dq;
    p.dq = 30 * s * s * (1 - s) * (1 - s) / T * dq;
    p.ddq = 60 * s * (1 - s) * (1 - 2 * s) / (T * T) * dq;
    t.samples.push_back(p);
  }
  return t;
}

}  // namespace cavla::test
