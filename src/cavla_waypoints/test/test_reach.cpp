#include <gtest/gtest.h>

#include <cavla_waypoints/errors.hpp>
#include <cavla_waypoints/reach.hpp>
#include <cavla_waypoints/validator.hpp>

#include "common.hpp"

using cavla::ReachStatus;
using cavla::test::panda;

namespace {

const cavla::Reacher& reacher() {
  static const cavla::Reacher r(panda(), 42);
  return r;
}

}  // namespace

TEST(OccupancyMap, DropsAndCountsNonFinitePointsAndTheRobotsOwnLinks) {
  const Eigen::VectorXd q = panda().rest_posture();
  const Eigen::Vector3d on_arm = panda().forward_kinematics(q).translation() + Eigen::Vector3d(0, 0, 0.05);
  const std::vector<Eigen::Vector3d> cloud = {
      {0.5, 0.3, 0.0}, {0.5, 0.3, 0.001}, {NAN, 0.0, 0.0}, {0.0, std::numeric_limits<double>::infinity(), 0.0}, on_arm};
  cavla::OccupancyStats stats;
  const auto map = cavla::OccupancyMap::from_points(cloud, 0.02, &panda(), &q, &stats);
  EXPECT_EQ(stats.input_points, 5u);
  EXPECT_EQ(stats.non_finite_dropped, 2u);
  EXPECT_EQ(stats.robot_excluded, 1u);
  EXPECT_EQ(stats.occupied_voxels, 1u);  // the two table points share a voxel
  EXPECT_EQ(map.size(), 1u);
  EXPECT_THROW(cavla::OccupancyMap::from_points(cloud, 0.0), cavla::WaypointsError);
}

TEST(Reacher, PlansAroundAWallThatBlocksTheStraightWayAndStaysCollisionFree) {
  int planned = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const auto scene = cavla::TabletopScene::random(panda(), seed);
    const auto map = cavla::OccupancyMap::from_points(scene.cloud_B, 0.02);
    cavla::ReachRequest req;
    req.q_start = scene.q_start;
    req.X_BE_goal = scene.X_BE_goal;
    req.planning_budget_s = 2.0;
    const auto r = reacher().reach(req, map);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << cavla::to_string(r.status) << ": " << r.message;
    planned += r.status == ReachStatus::kPlanned ? 1 : 0;
    EXPECT_TRUE(r.collision_free);
    // An independent dense check without padding, and the validator.
    const cavla::CollisionChecker exact(panda(), map, 0.0);
    for (const auto& s : r.trajectory.samples) ASSERT_FALSE(exact.collides(s.q)) << "seed " << seed << " t " << s.t_s;
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(7);
    EXPECT_TRUE(
        cavla::validate_trajectory(r.trajectory, panda().limits(), cavla::JointStart{scene.q_start, zero, zero}).valid);
    const Eigen::Isometry3d end = panda().forward_kinematics(r.trajectory.samples.back().q);
    EXPECT_LT((end.translation() - scene.X_BE_goal.translation()).norm(), 0.002);
  }
  EXPECT_GE(planned, 2) << "the wall should block the straight way in most scenes";
}

TEST(Reacher, ReportsStatusesForBlockedStartsAndUnreachableGoals) {
  const auto scene = cavla::TabletopScene::random(panda(), 9);
  // An obstacle on the axis of one of the arm's capsules at the start. (A point at the TCP itself
  // would sit between the open fingers, which is where a grasped object belongs.)
  const Eigen::Vector3d on_link = panda().placed_capsules(scene.q_start)[3].a_B;
  const auto blocked = cavla::OccupancyMap::from_points({on_link}, 0.02);
  cavla::ReachRequest req;
  req.q_start = scene.q_start;
  req.X_BE_goal = scene.X_BE_goal;
  EXPECT_EQ(reacher().reach(req, blocked).status, ReachStatus::kStartInCollision);
  const auto empty = cavla::OccupancyMap::from_points({}, 0.02);
  req.X_BE_goal.translation() = Eigen::Vector3d(2.0, 0.0, 0.3);
  EXPECT_EQ(reacher().reach(req, empty).status, ReachStatus::kGoalUnreachable);
}

TEST(Reacher, RejectsAPlanningBudgetOfZero) {
  const auto scene = cavla::TabletopScene::random(panda(), 1);
  cavla::ReachRequest req;
  req.q_start = scene.q_start;
  req.X_BE_goal = scene.X_BE_goal;
  req.planning_budget_s = 0.0;
  try {
    reacher().reach(req, cavla::OccupancyMap::from_points(scene.cloud_B, 0.02));
    FAIL() << "expected WaypointsError";
  } catch (const cavla::WaypointsError& e) {
    EXPECT_NE(std::string(e.what()).find("planning_budget_s"), std::string::npos) << e.what();
  }
  req.planning_budget_s = 1.0;
  req.planner = "AStar";
  EXPECT_THROW(reacher().reach(req, cavla::OccupancyMap::from_points(scene.cloud_B, 0.02)), cavla::WaypointsError);
}
