#include <gtest/gtest.h>

#include <cavla_common/config.hpp>
#include <cavla_sim/errors.hpp>
#include <cavla_sim/scene.hpp>
#include <filesystem>

namespace {

const std::string kConfig = CAVLA_CONFIG_DIR;

const cavla::Catalog& catalog() {
  static const cavla::Catalog c = cavla::Catalog::load(kConfig + "/sim/objects.yaml");
  return c;
}

std::vector<cavla::CameraModel> static_cameras() {
  std::vector<cavla::CameraModel> out;
  for (const auto& c : cavla::load_cameras(kConfig + "/cameras/tabletop.yaml")) {
    if (!c.X_EC) out.push_back(c);
  }
  return out;
}

std::string sim_error(const std::string& bddl) {
  try {
    cavla::build_scene(cavla::parse_bddl(bddl, "t.bddl"), catalog(), static_cameras(), 1);
  } catch (const cavla::SimError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a SimError";
  return "";
}

const char* kTask = R"((define (problem p) (:domain robosuite)
  (:regions (left (:target floor) (:ranges ((-0.1 -0.2 0.0 -0.1)))) (right (:target floor) (:ranges ((0.0 0.1 0.1 0.2)))))
  (:fixtures floor - floor)
  (:objects soda_can_1 - soda_can green_area_1 - green_area)
  (:init (On soda_can_1 floor_left) (On green_area_1 floor_right))
  (:goal (And (On soda_can_1 green_area_1)))))";

}  // namespace

TEST(Scene, BuildsEveryLiberoObjectTaskInsideItsRegions) {
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(CAVLA_TEST_DATA_DIR) + "/tasks/libero_object")) {
    if (entry.path().extension() != ".bddl") continue;
    const auto task = cavla::load_bddl(entry.path().string());
    const auto scene = cavla::build_scene(task, catalog(), static_cameras(), 7);
    ASSERT_EQ(scene.objects.size(), task.objects.size()) << entry.path();
    for (const auto& o : scene.objects) {
      // The object sits inside the ranges of its init region (in the table frame).
      const cavla::Region* region = nullptr;
      for (const auto& c : task.init) {
        if (c.arguments[0] == o.name) region = task.find_region(c.arguments[1]);
      }
      ASSERT_NE(region, nullptr);
      const Eigen::Vector2d p = o.X_BO.translation().head<2>() - catalog().table_centre_m;
      const auto& r = region->ranges[0];
      EXPECT_GE(p.x(), r[0] - 1e-12);
      EXPECT_LE(p.x(), r[2] + 1e-12);
      EXPECT_GE(p.y(), r[1] - 1e-12);
      EXPECT_LE(p.y(), r[3] + 1e-12);
    }
    EXPECT_NE(scene.mjcf.find("<compiler autolimits=\"true\""), std::string::npos);
  }
}

TEST(Scene, SameSeedSamePlacement) {
  const auto task = cavla::parse_bddl(kTask);
  const auto a = cavla::build_scene(task, catalog(), static_cameras(), 3);
  const auto b = cavla::build_scene(task, catalog(), static_cameras(), 3);
  const auto c = cavla::build_scene(task, catalog(), static_cameras(), 4);
  EXPECT_EQ(a.mjcf, b.mjcf);
  EXPECT_NE(a.mjcf, c.mjcf);
}

TEST(Scene, RefusesUnsupportedObjectsListingTheSupportedOnes) {
  std::string bddl = kTask;
  bddl.replace(bddl.find("soda_can_1 - soda_can"), 21, "soda_can_1 - teapot");
  const std::string msg = sim_error(bddl);
  EXPECT_NE(msg.find("unsupported type 'teapot'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("sugar_box"), std::string::npos) << msg;
}

TEST(Scene, RefusesEmptyRangesAndImpossiblePlacements) {
  std::string empty = kTask;
  empty.replace(empty.find("(-0.1 -0.2 0.0 -0.1)"), 20, "(0.1 -0.2 0.0 -0.1)");
  EXPECT_NE(sim_error(empty).find("empty range"), std::string::npos);
  // Two cans in a region smaller than one can: no placement without overlap exists.
  const std::string crowded = R"((define (problem p) (:regions (tiny (:target floor) (:ranges ((0 0 0.01 0.01)))))
    (:fixtures floor - floor) (:objects a - soda_can b - soda_can)
    (:init (On a floor_tiny) (On b floor_tiny)) (:goal (And (On a b)))))";
  const std::string msg = sim_error(crowded);
  EXPECT_NE(msg.find("could not place 'b'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("after 200 tries"), std::string::npos) << msg;
}

TEST(Scene, RefusesWristCamerasWithoutAnArm) {
  const auto task = cavla::parse_bddl(kTask);
  EXPECT_THROW(cavla::build_scene(task, catalog(), cavla::load_cameras(kConfig + "/cameras/tabletop.yaml"), 1),
               cavla::SimError);
}
