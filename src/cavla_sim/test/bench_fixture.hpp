#pragma once
// Shared by the bench's tests: the robot, catalog and cameras of the default configs, and small
// scenes built from BDDL text.
#include <cavla_common/config.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/scene.hpp>
#include <cavla_sim/simulation.hpp>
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

}  // namespace cavla::test
