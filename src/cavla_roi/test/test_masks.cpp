#include <gtest/gtest.h>

#include <cavla_common/task.hpp>
#include <cavla_common/testing/scratch_dir.hpp>
#include <cavla_depth/point_cloud.hpp>
#include <cavla_roi/detectors.hpp>
#include <cavla_roi/masks.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace fs = std::filesystem;

namespace {

cavla::Mask square(int w, int h, int u0, int v0, int size) {
  cavla::Mask m(w, h, 1, 0);
  for (int v = v0; v < v0 + size; ++v) {
    for (int u = u0; u < u0 + size; ++u) m.at(v, u) = 1;
  }
  return m;
}

/// A 64 x 64 camera 1 m above the base's origin plus 0.5 m in x, looking up (its axes the base's).
cavla::CameraModel looking_up() {
  cavla::CameraModel camera;
  camera.name = "test";
  camera.width = camera.height = 64;
  camera.fx = camera.fy = 50.0;
  camera.cx = camera.cy = 32.0;
  camera.X_BC.translation() = Eigen::Vector3d(0.5, 0.0, 1.0);
  return camera;
}

}  // namespace

TEST(RoiMask, IsTheDilatedUnionWithTheCoveredShareOfEachPatch) {
  const cavla::Mask a = square(64, 64, 0, 0, 16), b = square(64, 64, 40, 40, 8);
  cavla::RoiOptions o;
  o.dilation_px = 0;
  o.grid_rows = o.grid_cols = 4;  // 16 x 16 patches
  const cavla::RoiMask r = cavla::make_roi_mask(64, 64, {&a, nullptr, &b}, o);
  EXPECT_EQ(r.coverage, cavla::RoiCoverage::kPartial);
  EXPECT_EQ(cavla::count(r.mask), 16u * 16u + 8u * 8u);
  EXPECT_FLOAT_EQ(r.patch_weights(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(r.patch_weights(2, 2), 0.25f);  // pixels 40..47 of the patch 32..47
  EXPECT_FLOAT_EQ(r.patch_weights(3, 0), 0.0f);
  o.dilation_px = 2;
  const cavla::RoiMask d = cavla::make_roi_mask(64, 64, {&a, &b}, o);
  EXPECT_EQ(cavla::count(d.mask), 18u * 18u + 12u * 12u);  // clipped at the image border on one side
  o.grid_rows = 8;                                         // the grid is a parameter
  EXPECT_EQ(cavla::make_roi_mask(64, 64, {&a}, o).patch_weights.rows(), 8);
}

TEST(RoiMask, ReportsAnEmptyOrAFullMask) {
  const cavla::RoiMask empty = cavla::make_roi_mask(32, 32, {});
  EXPECT_EQ(empty.coverage, cavla::RoiCoverage::kEmpty);
  EXPECT_EQ(cavla::count(empty.mask), 32u * 32u);  // the whole image, so the rollout still runs
  ASSERT_EQ(empty.warnings.size(), 1u);
  const cavla::Mask all = square(32, 32, 0, 0, 32);
  EXPECT_EQ(cavla::make_roi_mask(32, 32, {&all}).coverage, cavla::RoiCoverage::kFull);
}

TEST(RoiMask, RefusesAPartOfAnotherSizeNamingBoth) {
  const cavla::Mask small = square(16, 16, 0, 0, 4);
  try {
    cavla::make_roi_mask(32, 24, {&small});
    FAIL();
  } catch (const cavla::RoiError& e) {
    EXPECT_NE(std::string(e.what()).find("16x16"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("32x24"), std::string::npos) << e.what();
  }
  EXPECT_THROW(cavla::iou(small, square(8, 8, 0, 0, 2)), cavla::RoiError);
}

TEST(MaskFileDetector, ReadsOnePngPerEntityAndFrameAndRefusesAnotherSize) {
  const cavla::testing::ScratchDir scratch("cavla_masks");
  const fs::path& dir = scratch.path;
  fs::create_directories(dir / "agentview" / "ketchup_1");
  cv::Mat png(48, 64, CV_8UC1, cv::Scalar(0));
  png(cv::Rect(10, 5, 20, 10)).setTo(255);
  cv::imwrite((dir / "agentview" / "ketchup_1" / "000003.png").string(), png);
  cavla::MaskFileDetector detector((dir / "{camera}" / "{instance}" / "{frame}.png").string());
  detector.set_frame(3);
  cavla::RgbdFrame frame;
  frame.camera = "agentview";
  const cavla::CameraModel camera = cavla::CameraModel::from_fovy("agentview", 64, 48, 45.0);
  const cavla::Detections d = detector.detect(frame, camera, {"ketchup_1", "basket_1"});
  ASSERT_EQ(d.found.size(), 1u);
  EXPECT_EQ(d.found[0].pixels, 200u);
  EXPECT_EQ(d.missing, std::vector<std::string>{"basket_1"});
  const cavla::CameraModel other = cavla::CameraModel::from_fovy("agentview", 128, 128, 45.0);
  try {
    detector.detect(frame, other, {"ketchup_1"});
    FAIL();
  } catch (const cavla::RoiError& e) {
    EXPECT_NE(std::string(e.what()).find("64x48"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("128x128"), std::string::npos) << e.what();
  }
}

TEST(Detectors, SegmentationFindsTheTaskObjectsAndKinematicsFindsTheGripper) {
  const auto suite = cavla::Suite::load(CAVLA_CONFIG_DIR "/suites/tabletop10.yaml");
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  const cavla::TaskSpec task = cavla::load_bddl(suite.task("pick_soda_can_green").bddl_path);
  // The hand 25 cm above the table in front of the static camera, fingers down.
  Eigen::Isometry3d X_BE = setup.robot.forward_kinematics(setup.robot.rest_posture());
  X_BE.translation() = Eigen::Vector3d(0.45, 0.05, 0.25);
  const cavla::IkResult ik = setup.robot.inverse_kinematics(X_BE, setup.robot.rest_posture());
  ASSERT_EQ(ik.status, cavla::IkStatus::kSolved);
  cavla::Simulation sim(cavla::build_scene(task, setup.catalog, setup.cameras, 3, &setup.robot), setup.robot, ik.q);
  cavla::SegmentationDetector detector(sim.segment_names());
  const auto& names = sim.segment_names();
  for (const std::string camera : {"agentview", "eye_in_hand"}) {
    SCOPED_TRACE(camera);
    const cavla::RgbdFrame frame = sim.render(camera, 128, 128);
    const cavla::CameraModel model = sim.camera_model(camera, 128, 128);
    const cavla::Detections d = detector.detect(frame, model, {"soda_can_1", "green_area_1", "no_such_thing"});
    EXPECT_EQ(d.missing.back(), "no_such_thing");
    if (camera == std::string("agentview")) {
      EXPECT_EQ(d.found.size(), 2u);
    }
    // The gripper from forward kinematics against the rendered hand and fingers.
    const cavla::Mask fk = cavla::gripper_mask(setup.robot, ik.q, model);
    cavla::Mask truth(128, 128, 1, 0);
    for (std::size_t i = 0; i < truth.data.size(); ++i) {
      const int id = frame.segmentation->data[i];
      if (id < 0) continue;
      const std::string& n = names[static_cast<std::size_t>(id)];
      truth.data[i] = (n == "panda_hand" || n == "panda_leftfinger" || n == "panda_rightfinger") ? 1 : 0;
    }
    // The capsules know nothing of occlusion (the wrist hides the hand's top from this side), so
    // the mask from kinematics must contain what is seen rather than equal it.
    std::size_t seen_and_covered = 0;
    for (std::size_t i = 0; i < truth.data.size(); ++i) seen_and_covered += (truth.data[i] && fk.data[i]) ? 1 : 0;
    const double covered =
        static_cast<double>(seen_and_covered) / static_cast<double>(std::max<std::size_t>(1, cavla::count(truth)));
    std::printf("%s: the kinematic gripper mask covers %.3f of the rendered gripper (IoU %.3f; %zu and %zu px)\n",
                camera.c_str(), covered, cavla::iou(fk, truth), cavla::count(fk), cavla::count(truth));
    ASSERT_GT(cavla::count(truth), 100u);
    // The ROI pools the static camera's tokens. In the wrist camera the fingers are ~10 cm
    // away and the capsules of the URDF sit off the rendered fingers (covered: 0.45): not yet used.
    if (camera == std::string("agentview")) {
      EXPECT_GE(covered, 0.9);
      EXPECT_LE(cavla::count(fk), 3 * cavla::count(truth));  // and not much more
    }
  }
  EXPECT_THROW(cavla::gripper_mask(setup.robot, ik.q, sim.camera_model("agentview", 128, 128), {"no_such_link"}),
               cavla::RoiError);
}

TEST(MaskCentroid, IsTheMeanOfTheMasksPointsWithDepthInTheBaseFrame) {
  const cavla::CameraModel camera = looking_up();
  cavla::Image<float> depth(64, 64, 1, 0.8f);
  const cavla::Mask m = square(64, 64, 48, 8, 8);
  // Half the mask 10 cm further along the camera's axis (up here): the mean sits between.
  for (int v = 8; v < 16; ++v) {
    for (int u = 52; u < 56; ++u) depth.at(v, u) = 0.9f;
  }
  const std::optional<Eigen::Vector3f> p = cavla::mask_centroid_B(depth, camera, m);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->z(), 1.85, 1e-5);
  EXPECT_NEAR(p->x(), 0.5 + 0.5 * ((50.0 - 32.0) / 50.0 * 0.8 + (54.0 - 32.0) / 50.0 * 0.9), 0.01);
  EXPECT_FALSE(cavla::mask_centroid_B(depth, camera, cavla::Mask(64, 64, 1, 0)).has_value());
  EXPECT_THROW(cavla::mask_centroid_B(depth, camera, square(32, 32, 0, 0, 4)), cavla::RoiError);
}

TEST(MaskTopCentre, IsTheMiddleOfAFlatMasksExtentWithDepthInTheBaseFrame) {
  const cavla::CameraModel camera = looking_up();
  cavla::Image<float> depth(64, 64, 1, 0.8f);
  const cavla::Mask m = square(64, 64, 48, 8, 8);  // pixels 48..55 across, 8..15 down
  const std::optional<Eigen::Vector3f> p = cavla::mask_top_centre_B(depth, camera, m);
  ASSERT_TRUE(p.has_value());
  // (u - cx) / fx * Z at the mean pixel 51.5 (or 52 with pixel centres at +0.5): x 0.312-0.32 m.
  EXPECT_NEAR(p->x(), 0.5 + 0.316, 0.01);
  EXPECT_NEAR(p->y(), (11.75 - 32.0) / 50.0 * 0.8, 0.01);
  EXPECT_NEAR(p->z(), 1.8, 1e-5);
  // Pixels without depth do not count: the left half of the mask has none.
  for (int v = 8; v < 16; ++v) {
    for (int u = 48; u < 52; ++u) depth.at(v, u) = 0.0f;
  }
  EXPECT_NEAR(cavla::mask_top_centre_B(depth, camera, m)->x(), 0.5 + (53.5 - 32.0) / 50.0 * 0.8, 0.01);
  // Only the points near the top count: the right column 10 cm higher (the camera looks up).
  for (int v = 8; v < 16; ++v) depth.at(v, 55) = 0.9f;
  const std::optional<Eigen::Vector3f> top = cavla::mask_top_centre_B(depth, camera, m);
  EXPECT_NEAR(top->z(), 1.9, 1e-5);
  EXPECT_NEAR(top->x(), 0.5 + (55.5 - 32.0) / 50.0 * 0.9, 0.01);
  // An empty mask, or one without depth, is nowhere.
  EXPECT_FALSE(cavla::mask_top_centre_B(depth, camera, cavla::Mask(64, 64, 1, 0)).has_value());
  EXPECT_FALSE(cavla::mask_top_centre_B(depth, camera, square(64, 64, 48, 8, 4)).has_value());
  // Sizes must agree, and the band cannot be negative.
  EXPECT_THROW(cavla::mask_top_centre_B(depth, camera, square(32, 32, 0, 0, 4)), cavla::RoiError);
  EXPECT_THROW(cavla::mask_top_centre_B(depth, camera, m, -0.01f), cavla::RoiError);
}

TEST(MaskTopCentre, FindsTheAxisAndTopOfEachBenchObjectWhereTheMeanLeansTowardsTheCamera) {
  const auto suite = cavla::Suite::load(CAVLA_CONFIG_DIR "/suites/tabletop10.yaml");
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  double worst_axis_m = 0.0, worst_top_m = 0.0, least_mean_axis_m = 1.0;
  for (const char* name : {"pick_soda_can_green", "pick_mustard_bottle_orange", "pick_sugar_box_orange",
                           "pick_can_of_peas_orange", "pick_soup_container_green"}) {
    const cavla::TaskSpec task = cavla::load_bddl(suite.task(name).bddl_path);
    for (const std::uint64_t seed : {1u, 2u, 3u}) {
      SCOPED_TRACE(std::string(name) + " seed " + std::to_string(seed));
      cavla::Simulation sim(cavla::build_scene(task, setup.catalog, setup.cameras, seed, &setup.robot), setup.robot,
                            setup.robot.rest_posture());
      const cavla::RgbdFrame frame = sim.render("agentview", 128, 128);
      const cavla::CameraModel camera = sim.camera_model("agentview", 128, 128);
      for (const cavla::PlacedObject& o : sim.scene().objects) {
        if (o.shape == "area") continue;
        const cavla::Detections one = cavla::SegmentationDetector(sim.segment_names()).detect(frame, camera, {o.name});
        ASSERT_EQ(one.found.size(), 1u) << o.name;
        const Eigen::Vector3d p_BO = sim.object_pose(o.name).translation();
        const Eigen::Vector3f top = *cavla::mask_top_centre_B(frame.depth, camera, one.found[0].mask);
        // The mean of every point of the mask, for the record of why it is not the estimate.
        cavla::Image<float> masked = frame.depth;
        for (std::size_t i = 0; i < masked.data.size(); ++i) masked.data[i] *= one.found[0].mask.data[i] ? 1.0f : 0.0f;
        const Eigen::Vector3f mean =
            cavla::BackProjector().backproject(masked, camera, cavla::CloudFrame::kBase).xyz.rowwise().mean();
        const double axis_m = (top.head<2>().cast<double>() - p_BO.head<2>()).norm();
        const double top_m = std::abs(top.z() - (p_BO.z() + o.size_m.z()));
        // Within a pixel's footprint (0.6 cm across, 0.8 cm deep on the table): the far edge of
        // the top face ends at the last pixel row whose centre falls on it.
        EXPECT_LT(axis_m, 0.005) << o.name;
        EXPECT_LT(top_m, 0.002) << o.name;
        worst_axis_m = std::max(worst_axis_m, axis_m);
        worst_top_m = std::max(worst_top_m, top_m);
        least_mean_axis_m = std::min(least_mean_axis_m, (mean.head<2>().cast<double>() - p_BO.head<2>()).norm());
      }
    }
  }
  std::printf(
      "top-face centre: at most %.2f cm off the axis, %.2f cm off the top; the mean of every point at least "
      "%.2f cm off the axis\n",
      100.0 * worst_axis_m, 100.0 * worst_top_m, 100.0 * least_mean_axis_m);
}

namespace {

/// A sugar box standing on the green area (its start region is the area's; BOX_REGION), and a
/// soda can.
constexpr const char* kBoxOnTheArea = R"((define (problem box_on_the_area)
  (:domain robosuite)
  (:language Place the soda can in the green area)
  (:regions
    (can_region (:target main_table) (:ranges ((0.130 -0.020 0.170 0.020))))
    (box_region (:target main_table) (:ranges (BOX_REGION)))
    (green_area_region (:target main_table) (:ranges ((-0.140 -0.210 -0.120 -0.190)))))
  (:fixtures main_table - table)
  (:objects sugar_box_1 - sugar_box soda_can_1 - soda_can green_area_1 - green_area)
  (:init (On sugar_box_1 main_table_box_region) (On soda_can_1 main_table_can_region)
         (On green_area_1 main_table_green_area_region))
  (:goal (And (On soda_can_1 green_area_1)))))";

/// Distance from `p_B` to the footprint of an upright box `o`, m (0 inside).
/// What the agentview sees of a scene as it starts, 128 x 128: the frame, its camera and the
/// segmentation masks of `names`.
struct FirstView {
  cavla::RgbdFrame frame;
  cavla::CameraModel camera;
  cavla::Detections d;
};

FirstView first_view(cavla::Simulation& sim, const std::vector<std::string>& names) {
  FirstView v{sim.render("agentview", 128, 128), sim.camera_model("agentview", 128, 128), {}};
  v.d = cavla::SegmentationDetector(sim.segment_names()).detect(v.frame, v.camera, names);
  return v;
}

double distance_to_footprint(const Eigen::Vector2d& p_B, const cavla::PlacedObject& o, const Eigen::Isometry3d& X_BO) {
  const Eigen::Vector3d p_O = X_BO.inverse() * Eigen::Vector3d(p_B.x(), p_B.y(), X_BO.translation().z());
  const Eigen::Vector2d outside = (p_O.head<2>().cwiseAbs() - 0.5 * o.size_m.head<2>()).cwiseMax(0.0);
  return outside.norm();
}

}  // namespace

TEST(FreePlace, PutsTheNextObjectBesideOneOnTheAreaAndOnAnEmptyAreaAtItsCentre) {
  const auto suite = cavla::Suite::load(CAVLA_CONFIG_DIR "/suites/tabletop10.yaml");
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  const auto with_box_at = [](const std::string& region) {
    std::string text = kBoxOnTheArea;
    text.replace(text.find("BOX_REGION"), 10, region);
    return cavla::parse_bddl(text, "box_on_the_area.bddl");
  };
  const cavla::TaskSpec task = with_box_at("(-0.140 -0.210 -0.120 -0.190)");
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    cavla::Simulation sim(cavla::build_scene(task, setup.catalog, setup.cameras, seed, &setup.robot), setup.robot,
                          setup.robot.rest_posture());
    const auto [frame, camera, d] = first_view(sim, {"green_area_1", "sugar_box_1", "soda_can_1"});
    ASSERT_EQ(d.found.size(), 3u);
    const cavla::Mask& area = d.found[0].mask;
    const cavla::Mask& box = d.found[1].mask;
    const cavla::Mask& can = d.found[2].mask;
    const auto placed = [&](const std::string& name) {
      return *std::find_if(sim.scene().objects.begin(), sim.scene().objects.end(),
                           [&](const cavla::PlacedObject& o) { return o.name == name; });
    };
    const Eigen::Vector3d p_area = sim.object_pose("green_area_1").translation();
    const Eigen::Isometry3d X_box = sim.object_pose("sugar_box_1");
    ASSERT_LT((X_box.translation() - p_area).head<2>().norm(), 0.03) << "the box stands on the area";
    // Beside the box, with room for the can (3.3 cm in radius), and its centre on the area.
    const Eigen::Vector3f spot = *cavla::free_place_B(frame.depth, camera, area, {&box});
    const double room_m = distance_to_footprint(spot.head<2>().cast<double>(), placed("sugar_box_1"), X_box);
    const Eigen::Vector2d off = (spot.head<2>().cast<double>() - p_area.head<2>()).cwiseAbs();
    std::printf(
        "seed %u: the spot (%.3f, %.3f) m leaves %.1f cm beside the box, %.1f and %.1f cm from the area's "
        "centre\n",
        static_cast<unsigned>(seed), spot.x(), spot.y(), 100.0 * room_m, 100.0 * off.x(), 100.0 * off.y());
    EXPECT_GT(room_m, 0.033);
    EXPECT_LT(off.maxCoeff(), 0.5 * placed("green_area_1").size_m.x());
    EXPECT_NEAR(spot.z(), p_area.z() + placed("green_area_1").size_m.z(), 0.003);
    // No occupant, or one far away: the area's centre, as mask_top_centre_B gives it.
    const Eigen::Vector3f alone = *cavla::free_place_B(frame.depth, camera, area, {});
    EXPECT_EQ(alone, *cavla::mask_top_centre_B(frame.depth, camera, area));
    EXPECT_EQ(*cavla::free_place_B(frame.depth, camera, area, {&can, nullptr}), alone);
    // An object's mask is not flat: its top's centre, whatever stands near it.
    EXPECT_EQ(*cavla::free_place_B(frame.depth, camera, box, {&area}),
              *cavla::mask_top_centre_B(frame.depth, camera, box));
  }
  // The box beside the area, 3 cm or more off its edge: not on it, so the empty area's centre.
  const cavla::TaskSpec beside = with_box_at("(-0.140 -0.060 -0.120 -0.050)");
  cavla::Simulation sim(cavla::build_scene(beside, setup.catalog, setup.cameras, 1, &setup.robot), setup.robot,
                        setup.robot.rest_posture());
  const auto [frame, camera, d] = first_view(sim, {"green_area_1", "sugar_box_1"});
  ASSERT_EQ(d.found.size(), 2u);
  EXPECT_EQ(*cavla::free_place_B(frame.depth, camera, d.found[0].mask, {&d.found[1].mask}),
            *cavla::mask_top_centre_B(frame.depth, camera, d.found[0].mask));
  const cavla::Mask none(128, 128, 1, 0);
  cavla::FreePlaceOptions bad;
  bad.cell_m = 0.0;
  EXPECT_THROW(cavla::free_place_B(cavla::Image<float>(128, 128, 1, 1.0f),
                                   cavla::CameraModel::from_fovy("c", 128, 128, 45.0), none, {}, bad),
               cavla::RoiError);
}

TEST(FreePlace, IsWhereTheExpertSetsAnObjectDownBesideOneAlreadyOnTheArea) {
  // tabletop10_cluttered's layouts, as the demos are made: the token the policy is trained on
  // (free_place_B of the first frame) and the spot the expert sets the object down on come from
  // one rule, the one from the masks, the other from the scene's ground truth.
  const auto suite = cavla::Suite::load(CAVLA_CONFIG_DIR "/suites/tabletop10_cluttered.yaml");
  const cavla::BenchSetup setup = cavla::BenchSetup::load(suite);
  const cavla::TaskSpec task = cavla::load_bddl(suite.task("pick_soda_can_orange_beside_sugar_box").bddl_path);
  for (const std::uint64_t seed : {1u, 2u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    cavla::Simulation sim(cavla::build_scene(task, setup.catalog, setup.cameras, seed, &setup.robot), setup.robot,
                          setup.robot.rest_posture());
    const auto [frame, camera, d] = first_view(sim, {"orange_area_1", "sugar_box_1"});
    ASSERT_EQ(d.found.size(), 2u);
    const Eigen::Vector3f token = *cavla::free_place_B(frame.depth, camera, d.found[0].mask, {&d.found[1].mask});
    const Eigen::Vector3d p_area = sim.object_pose("orange_area_1").translation();
    const Eigen::Vector3d p_box = sim.object_pose("sugar_box_1").translation();
    ASSERT_GT((token.head<2>().cast<double>() - p_area.head<2>()).norm(), 0.03) << "the token is off the centre";
    cavla::ScriptedExpert expert(setup.robot);
    cavla::RolloutOptions options;
    options.max_steps = 600;
    const cavla::RolloutResult r = cavla::run_rollout(sim, task, expert, options);
    ASSERT_TRUE(r.success) << r.failure;
    const Eigen::Vector3d p_can = sim.object_pose("soda_can_1").translation();
    std::printf("seed %u: token (%.3f, %.3f) m, the can set down at (%.3f, %.3f) m\n", static_cast<unsigned>(seed),
                token.x(), token.y(), p_can.x(), p_can.y());
    EXPECT_LT((p_can.head<2>() - token.head<2>().cast<double>()).norm(), 0.015);
    EXPECT_LT((sim.object_pose("sugar_box_1").translation() - p_box).norm(), 0.01) << "the box was not pushed";
  }
}
