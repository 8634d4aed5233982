#include <gtest/gtest.h>

#include <cavla_common/task.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>

namespace {

const std::string kSuite = CAVLA_CONFIG_DIR "/suites/tabletop10.yaml";

cavla::AppearanceCatalog bench_catalog() { return cavla::AppearanceCatalog::load(CAVLA_CONFIG_DIR "/sim/objects.yaml"); }

/// The segmentation detector's masks: the ground truth the others are held to.
std::map<std::string, cavla::Mask> truth_of(cavla::Simulation& sim, const cavla::RgbdFrame& frame,
                                            const cavla::CameraModel& camera, const std::vector<std::string>& names) {
  cavla::SegmentationDetector truth(sim.segment_names());
  std::map<std::string, cavla::Mask> out;
  for (auto& d : truth.detect(frame, camera, names).found) out[d.instance] = d.mask;
  return out;
}

/// Detects `names` in the static camera of `task`'s scene for `seed` and holds each mask to the
/// segmentation's. Returns the IoUs.
std::vector<double> detection_ious(const cavla::BenchSetup& setup, const cavla::TaskSpec& task, std::uint64_t seed,
                                   const std::vector<std::string>& names, cavla::PointCloudDetector& detector) {
  auto sim = cavla::make_simulation(setup, task, seed, true);
  const cavla::CameraModel camera = sim->camera_model("agentview", 128, 128);
  const cavla::RgbdFrame frame = sim->render("agentview", 128, 128);
  detector.set_scene(cavla::instance_types(task));
  detector.set_robot(&setup.robot, sim->robot_state().q);
  const cavla::Detections found = detector.detect(frame, camera, names);
  const auto truth = truth_of(*sim, frame, camera, names);
  std::vector<double> out;
  for (const std::string& name : names) {
    SCOPED_TRACE(task.problem_name + " seed " + std::to_string(seed) + " " + name);
    if (!truth.count(name)) continue;  // hidden from this camera
    const auto it = std::find_if(found.found.begin(), found.found.end(),
                                 [&](const cavla::Detection& d) { return d.instance == name; });
    EXPECT_NE(it, found.found.end()) << "not detected";
    const double iou = it == found.found.end() ? 0.0 : cavla::iou(it->mask, truth.at(name));
    std::printf("%-36s seed %d %-26s IoU %.3f (%zu px, truth %zu px)\n", task.problem_name.c_str(),
                static_cast<int>(seed), name.c_str(), iou, it == found.found.end() ? 0 : it->pixels,
                cavla::count(truth.at(name)));
    EXPECT_GE(iou, 0.8);
    out.push_back(iou);
  }
  return out;
}

}  // namespace

TEST(PointCloudDetector, FindsEveryObjectAndAreaOfTheBenchScenesWithIoUOfAtLeastEightTenths) {
  const auto suite = cavla::Suite::load(kSuite);
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  cavla::PointCloudDetector detector(bench_catalog());
  // tabletop10's tasks share one scene per seed: several seeds give several layouts. Every
  // object and area counts (its BDDL files name no :obj_of_interest).
  const cavla::TaskSpec task = cavla::load_bddl(suite.task("pick_soda_can_green").bddl_path);
  std::vector<std::string> names;
  for (const cavla::Instance& i : task.objects) names.push_back(i.name);
  std::vector<double> all;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const auto ious = detection_ious(setup, task, seed, names, detector);
    all.insert(all.end(), ious.begin(), ious.end());
  }
  ASSERT_GE(all.size(), 36u);
  std::printf("%zu masks, worst IoU %.3f\n", all.size(), *std::min_element(all.begin(), all.end()));
}

TEST(PointCloudDetector, FindsTheObjectsOfInterestOfTheLiberoObjectScenes) {
  const auto suite = cavla::Suite::load(CAVLA_CONFIG_DIR "/suites/libero_object.yaml");
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  cavla::PointCloudDetector detector(bench_catalog());
  std::vector<double> all;
  for (const cavla::SuiteTask& st : suite.tasks) {
    const cavla::TaskSpec task = cavla::load_bddl(st.bddl_path);
    const auto ious = detection_ious(setup, task, 1, task.obj_of_interest, detector);
    all.insert(all.end(), ious.begin(), ious.end());
  }
  ASSERT_GE(all.size(), 10u);
  std::printf("%zu masks, worst IoU %.3f\n", all.size(), *std::min_element(all.begin(), all.end()));
}
