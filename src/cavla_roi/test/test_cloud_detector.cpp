#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <cavla_common/rotation.hpp>
#include <cavla_common/task.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/masks.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>

namespace {

const std::string kSuite = CAVLA_CONFIG_DIR "/suites/tabletop10.yaml";

cavla::AppearanceCatalog bench_catalog() {
  return cavla::AppearanceCatalog::load(CAVLA_CONFIG_DIR "/sim/objects.yaml");
}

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

/// Runs the scripted expert on `task_id` and tracks what its goal names (the objects carried and
/// their target area) from the point-cloud detector's first masks, holding every step to the
/// segmentation. Two objects' masks never share a pixel: one object is never tracked as another
/// (an object's mask and its area's do, where it stands).
void track_through_episode(const std::string& task_id, std::uint64_t seed) {
  SCOPED_TRACE(task_id + " seed " + std::to_string(seed));
  const auto suite = cavla::Suite::load(kSuite);
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  const cavla::TaskSpec task = cavla::load_bddl(suite.task(task_id).bddl_path);
  auto sim = cavla::make_simulation(setup, task, seed, true);
  const cavla::CameraModel camera = sim->camera_model("agentview", 128, 128);
  // The goal (On X Y) ...: each X is carried onto its Y, the first one first.
  ASSERT_GE(task.goal.children.size(), 1u);
  std::vector<std::string> names;
  for (const auto& child : task.goal.children) {
    for (const std::string& a : child.arguments) {
      if (std::find(names.begin(), names.end(), a) == names.end()) names.push_back(a);
    }
  }
  const std::string& carried = task.goal.children.back().arguments.at(0);  // the last one carried
  cavla::EntityTracker tracker(bench_catalog());
  cavla::ScriptedExpert expert(setup.robot);
  cavla::RolloutOptions options;
  options.render = true;
  double worst = 1.0;
  int steps = 0, lifted_steps = 0, hidden = 0;
  std::map<std::string, std::size_t> first_pixels;
  const double rest_height = sim->object_pose(carried).translation().z();
  const auto result = cavla::run_rollout(*sim, task, expert, options, [&](int step, const auto& frames) {
    const cavla::RgbdFrame& frame = frames.at("agentview");
    const auto truth = truth_of(*sim, frame, camera, names);
    if (step == 0) {
      for (const auto& [n, m] : truth) first_pixels[n] = cavla::count(m);
      cavla::PointCloudDetector detector(bench_catalog());
      detector.set_scene(cavla::instance_types(task));
      detector.set_robot(&setup.robot, sim->robot_state().q);
      ASSERT_TRUE(tracker.start(frame, camera, detector.detect(frame, camera, names)));
      ASSERT_EQ(tracker.tracks().size(), names.size());
      return;
    }
    tracker.set_robot(&setup.robot, sim->robot_state().q);
    const cavla::Detections d = tracker.update(frame, camera);
    for (const std::string& name : names) {
      // Mostly hidden by the arm (under 15% of the first frame's view): a sliver's IoU measures its
      // boundary pixels, not the tracker.
      if (!truth.count(name) || cavla::count(truth.at(name)) < cavla::kMostlyHiddenShare * first_pixels[name]) {
        ++hidden;
        continue;
      }
      const auto it = std::find_if(d.found.begin(), d.found.end(), [&](const auto& x) { return x.instance == name; });
      const double iou = it == d.found.end() ? 0.0 : cavla::iou(it->mask, truth.at(name));
      EXPECT_GE(iou, 0.7) << name << " at step " << step << ": IoU " << iou << " (" << cavla::count(truth.at(name))
                          << " px seen)";
      worst = std::min(worst, iou);
    }
    const auto flat = [&](const std::string& instance) {
      return std::any_of(tracker.tracks().begin(), tracker.tracks().end(),
                         [&](const cavla::Track& t) { return t.instance == instance && t.flat; });
    };
    for (std::size_t a = 0; a < d.found.size(); ++a) {
      for (std::size_t b = a + 1; b < d.found.size(); ++b) {
        if (flat(d.found[a].instance) || flat(d.found[b].instance)) continue;  // an object stands on its area
        std::size_t shared = 0;
        for (std::size_t i = 0; i < d.found[a].mask.data.size(); ++i)
          shared += d.found[a].mask.data[i] && d.found[b].mask.data[i] ? 1 : 0;
        EXPECT_EQ(shared, 0u) << d.found[a].instance << " and " << d.found[b].instance << " share " << shared
                              << " pixels at step " << step;
      }
    }
    ++steps;
    if (sim->object_pose(carried).translation().z() > rest_height + 0.03) ++lifted_steps;
  });
  EXPECT_TRUE(result.success) << result.failure;
  EXPECT_GT(lifted_steps, 10);                                    // it was carried, not only watched
  EXPECT_LT(hidden, steps * static_cast<int>(names.size()) / 5);  // most masks were held to the truth
  std::printf("%s seed %d: %d steps (%d with %s lifted), worst IoU %.3f; %d masks skipped as mostly hidden\n",
              task_id.c_str(), static_cast<int>(seed), steps, lifted_steps, carried.c_str(), worst, hidden);
}

TEST(EntityTracker, FollowsTheObjectThroughAGraspAndCarryWithIoUOfAtLeastSevenTenthsAtEveryStep) {
  // A short can, and a layout where the arm hides the target area for a while.
  track_through_episode("pick_soda_can_green", 2);
  track_through_episode("pick_can_of_peas_orange", 4);
  track_through_episode("pick_can_of_peas_orange", 1);
}

TEST(EntityTracker, KeepsTwoObjectsApartWhenTheSecondIsSetDownBesideTheFirst) {
  // A compound: the mustard bottle lowered beside the sugar box already on the orange area. The
  // two touch, and one cluster of the cloud holds both; each track keeps its own object.
  track_through_episode("both_sugar_box_mustard_bottle_orange", 1);
}

namespace {

/// A box standing on the table (z = 0), base frame.
struct Block {
  std::string name;
  Eigen::Vector3d centre_B;  ///< of its footprint, z = 0, m
  Eigen::Vector3d half_m;    ///< half extents, m (z: half its height)
  Eigen::Vector3i rgb;
};

/// Ray-cast frame of the table and `blocks` for `camera`, with each block's true mask.
cavla::RgbdFrame cast_frame(const cavla::CameraModel& camera, const std::vector<Block>& blocks,
                            std::map<std::string, cavla::Mask>& truth) {
  cavla::RgbdFrame f;
  f.camera = camera.name;
  f.rgb = cavla::Image<std::uint8_t>(camera.width, camera.height, 3, 0);
  f.depth = cavla::Image<float>(camera.width, camera.height, 1, 0.0f);
  truth.clear();
  for (const Block& b : blocks) truth[b.name] = cavla::Mask(camera.width, camera.height, 1, 0);
  const Eigen::Vector3d o = camera.X_BC.translation();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d d_C((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
      const Eigen::Vector3d d = camera.X_BC.linear() * d_C;                                  // t along it is the depth
      double best = d.z() < 0.0 ? -o.z() / d.z() : std::numeric_limits<double>::infinity();  // the table
      Eigen::Vector3i rgb(120, 100, 80);
      const Block* hit = nullptr;
      for (const Block& b : blocks) {  // slabs
        const Eigen::Vector3d lo = b.centre_B - Eigen::Vector3d(b.half_m.x(), b.half_m.y(), 0.0);
        const Eigen::Vector3d hi = b.centre_B + Eigen::Vector3d(b.half_m.x(), b.half_m.y(), 2.0 * b.half_m.z());
        double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {
          const double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
          t0 = std::max(t0, std::min(ta, tb));
          t1 = std::min(t1, std::max(ta, tb));
        }
        if (t0 <= t1 && t0 < best) {
          best = t0;
          rgb = b.rgb;
          hit = &b;
        }
      }
      if (!std::isfinite(best)) continue;
      f.depth.at(v, u) = static_cast<float>(best);
      for (int c = 0; c < 3; ++c) f.rgb.at(v, u, c) = static_cast<std::uint8_t>(rgb[c]);
      if (hit) truth[hit->name].at(v, u) = 1;
    }
  }
  return f;
}

}  // namespace

TEST(EntityTracker, GivesEachOfTwoObjectsOfOneColourItsOwnPointsWhenTheyTouch) {
  // A can of the box's colour slides along the table to 4 mm from the box, under the cloud's
  // clustering tolerance (1.5 cm), stays, then slides back: while they touch, the cloud has one
  // cluster where there are two objects.
  cavla::CameraModel camera = cavla::CameraModel::from_fovy("agentview", 128, 128, 45.0);
  camera.X_BC = cavla::look_at(Eigen::Vector3d(1.1, 0.0, 0.6), Eigen::Vector3d(0.45, 0.05, 0.05));
  Block box{"box_1", {0.45, 0.0, 0.0}, {0.03, 0.03, 0.08}, {200, 170, 40}};
  Block can{"can_1", {0.45, 0.22, 0.0}, {0.025, 0.025, 0.05}, {196, 168, 44}};
  std::vector<double> can_y;
  for (double y = 0.22; y > 0.059; y -= 0.012) can_y.push_back(y);
  for (int k = 0; k < 6; ++k) can_y.push_back(0.059);  // 4 mm from the box
  for (double y = 0.059; y < 0.2; y += 0.012) can_y.push_back(y);
  std::map<std::string, cavla::Mask> truth;
  can.centre_B.y() = can_y.front();
  const cavla::RgbdFrame first = cast_frame(camera, {box, can}, truth);
  cavla::Detections initial;
  for (const auto& [name, mask] : truth) initial.found.push_back({name, mask, cavla::count(mask)});
  cavla::EntityTracker tracker(bench_catalog());
  ASSERT_TRUE(tracker.start(first, camera, initial));
  int touching = 0;
  for (std::size_t k = 1; k < can_y.size(); ++k) {
    can.centre_B.y() = can_y[k];
    const cavla::RgbdFrame frame = cast_frame(camera, {box, can}, truth);
    const cavla::Detections d = tracker.update(frame, camera);
    ASSERT_EQ(d.found.size(), 2u) << "frame " << k << ", the can at y = " << can_y[k];
    touching += can_y[k] < 0.06 ? 1 : 0;
    std::size_t shared = 0;
    for (std::size_t i = 0; i < d.found[0].mask.data.size(); ++i)
      shared += d.found[0].mask.data[i] && d.found[1].mask.data[i] ? 1 : 0;
    EXPECT_EQ(shared, 0u) << "frame " << k << ", the can at y = " << can_y[k];
    for (const cavla::Detection& x : d.found) {
      // The footprint the tracker adds under a standing object is table, not in the truth.
      EXPECT_GE(cavla::iou(x.mask, truth.at(x.instance)), 0.75)
          << x.instance << " at frame " << k << ", the can at y = " << can_y[k];
    }
  }
  EXPECT_GE(touching, 6);
}

TEST(ViewHold, StandsInForAStillBoxWhileSomethingInFrontHidesItAndLetsGoWhenTheBoxLeaves) {
  // A grey slab comes down between the camera and a standing box, as the arm does when it
  // carries a compound's second object past the first, then goes. The tracker's mask shrinks to
  // what is still seen, and the top read from it slides down; the held view keeps the top.
  cavla::CameraModel camera = cavla::CameraModel::from_fovy("agentview", 128, 128, 45.0);
  camera.X_BC = cavla::look_at(Eigen::Vector3d(1.1, 0.0, 0.6), Eigen::Vector3d(0.45, 0.05, 0.05));
  Block box{"box_1", {0.45, 0.0, 0.0}, {0.03, 0.03, 0.08}, {200, 170, 40}};
  Block slab{"slab", {0.72, 0.0, 0.0}, {0.02, 0.08, 0.03}, {90, 90, 95}};
  std::map<std::string, cavla::Mask> truth;
  const cavla::RgbdFrame first = cast_frame(camera, {box}, truth);
  cavla::Detections initial;
  initial.found.push_back({"box_1", truth.at("box_1"), cavla::count(truth.at("box_1"))});
  cavla::EntityTracker tracker(bench_catalog());
  ASSERT_TRUE(tracker.start(first, camera, initial));
  cavla::ViewHold hold;
  ASSERT_EQ(hold.update(&initial.found[0].mask, first.depth), cavla::ViewHold::State::kSeen);
  const Eigen::Vector3f top_B = *cavla::mask_top_centre_B(first.depth, camera, hold.mask());
  ASSERT_NEAR(top_B.z(), 0.16f, 0.01f);
  const auto track = [&](const std::vector<Block>& blocks) {
    const cavla::RgbdFrame frame = cast_frame(camera, blocks, truth);
    const cavla::Detections d = tracker.update(frame, camera);
    const auto it = std::find_if(d.found.begin(), d.found.end(), [](const auto& x) { return x.instance == "box_1"; });
    const cavla::Mask* mask = it == d.found.end() ? nullptr : &it->mask;
    const cavla::ViewHold::State state = hold.update(mask, frame.depth);
    // The top as the tracker's own mask gives it (none while the track is lost).
    std::optional<Eigen::Vector3f> tracked;
    if (mask != nullptr) tracked = cavla::mask_top_centre_B(frame.depth, camera, *mask);
    return std::make_pair(state, tracked);
  };
  double lowest_tracked_top_m = 1.0;
  int held = 0;
  for (double z = 0.42; z >= 0.22; z -= 0.02) {  // its underside's height, m
    slab.centre_B.z() = z;
    const auto [state, tracked] = track({box, slab});
    const std::size_t hidden = cavla::count(initial.found[0].mask) - cavla::count(truth.at("box_1"));
    SCOPED_TRACE("the slab at z = " + std::to_string(z) + ", " + std::to_string(hidden) + " pixels of the box hidden");
    if (tracked) lowest_tracked_top_m = std::min(lowest_tracked_top_m, static_cast<double>(tracked->z()));
    if (hidden == 0) {
      EXPECT_EQ(state, cavla::ViewHold::State::kSeen);
      continue;
    }
    ASSERT_EQ(state, cavla::ViewHold::State::kHeld);
    ++held;
    const Eigen::Vector3f read_B = *cavla::mask_top_centre_B(hold.depth_m(), camera, hold.mask());
    EXPECT_LT((read_B - top_B).norm(), 1e-3f);
  }
  std::printf("held in %d frames; the tracked top as low as %.3f m, the held one at %.3f m\n", held,
              lowest_tracked_top_m, top_B.z());
  EXPECT_GE(held, 4);
  EXPECT_LT(lowest_tracked_top_m, top_B.z() - 0.02);  // what the held view mends
  // The slab gone: the frame's own view again.
  EXPECT_EQ(track({box}).first, cavla::ViewHold::State::kSeen);
  EXPECT_EQ(cavla::iou(hold.mask(), truth.at("box_1")), 1.0);
  // Knocked away while hidden: its pixels now see the table behind, and the view is let go.
  slab.centre_B.z() = 0.3;
  box.centre_B.y() = 0.3;
  EXPECT_EQ(track({slab}).first, cavla::ViewHold::State::kGone);
  EXPECT_TRUE(hold.mask().empty());
}

TEST(ViewHold, RefusesImagesOfAnotherSizeAndBadOptionsNamingThem) {
  cavla::ViewHold hold;
  const cavla::Mask mask(8, 6, 1, 1);
  EXPECT_THROW(
      {
        try {
          hold.update(&mask, cavla::Image<float>(8, 5, 1, 1.0f));
        } catch (const cavla::RoiError& e) {
          EXPECT_NE(std::string(e.what()).find("the mask is 8x6, the depth image 8x5"), std::string::npos) << e.what();
          throw;
        }
      },
      cavla::RoiError);
  ASSERT_EQ(hold.update(&mask, cavla::Image<float>(8, 6, 1, 1.0f)), cavla::ViewHold::State::kSeen);
  EXPECT_THROW(hold.update(nullptr, cavla::Image<float>(4, 4, 1, 1.0f)), cavla::RoiError);
  cavla::ViewHoldOptions bad;
  bad.moved_share = 0.0;
  EXPECT_THROW(cavla::ViewHold{bad}, cavla::RoiError);
  EXPECT_STREQ(cavla::to_string(cavla::ViewHold::State::kHeld), "held");
}

TEST(PointCloudDetector, ReportsNoDetectionsWithTheReasonForAnEmptyCloud) {
  const cavla::CameraModel camera = cavla::CameraModel::from_fovy("agentview", 32, 24, 45.0);
  cavla::RgbdFrame frame;
  frame.camera = "agentview";
  frame.rgb = cavla::Image<std::uint8_t>(32, 24, 3, 128);
  frame.depth = cavla::Image<float>(32, 24, 1, 0.0f);  // no return anywhere
  cavla::PointCloudDetector detector(bench_catalog());
  const cavla::Detections d = detector.detect(frame, camera, {"ketchup_1", "orange_area_1"});
  EXPECT_TRUE(d.found.empty());
  EXPECT_EQ(d.missing, (std::vector<std::string>{"ketchup_1", "orange_area_1"}));
  ASSERT_EQ(d.warnings.size(), 1u);
  EXPECT_NE(d.warnings[0].find("point cloud of camera 'agentview' is empty"), std::string::npos) << d.warnings[0];
  EXPECT_NE(d.warnings[0].find("0 of 768 pixels had valid depth"), std::string::npos) << d.warnings[0];
  // A tracker started on it tracks nothing and says why.
  cavla::EntityTracker tracker(bench_catalog());
  EXPECT_FALSE(tracker.start(frame, camera, d));
  ASSERT_EQ(tracker.warnings().size(), 1u);
  EXPECT_EQ(tracker.update(frame, camera).warnings, std::vector<std::string>{"the tracker was not started"});
}

TEST(PointCloudDetector, RefusesAFrameOfAnotherCameraAndAnUnknownType) {
  const cavla::CameraModel camera = cavla::CameraModel::from_fovy("agentview", 32, 24, 45.0);
  cavla::RgbdFrame frame;
  frame.camera = "eye_in_hand";
  frame.rgb = cavla::Image<std::uint8_t>(32, 24, 3, 128);
  frame.depth = cavla::Image<float>(32, 24, 1, 1.0f);
  cavla::PointCloudDetector detector(bench_catalog());
  try {
    detector.detect(frame, camera, {"ketchup_1"});
    FAIL();
  } catch (const cavla::RoiError& e) {
    EXPECT_NE(std::string(e.what()).find("'eye_in_hand'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'agentview'"), std::string::npos) << e.what();
  }
  frame.camera = "agentview";
  try {
    detector.detect(frame, camera, {"teapot_1"});
    FAIL();
  } catch (const cavla::RoiError& e) {
    EXPECT_NE(std::string(e.what()).find("type 'teapot'"), std::string::npos) << e.what();
  }
  frame.rgb = cavla::Image<std::uint8_t>();
  EXPECT_THROW(detector.detect(frame, camera, {"ketchup_1"}), cavla::RoiError);
}
