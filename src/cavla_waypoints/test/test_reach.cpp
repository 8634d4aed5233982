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

TEST(CollisionChecker, NamesTheFirstSegmentOfAChainThatPassesAnObstacle) {
  // The chain of the deployed loop: the start, then one joint target per waypoint.
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const auto scene = cavla::TabletopScene::random(panda(), seed);
    const auto map = cavla::OccupancyMap::from_points(scene.cloud_B, 0.02);
    const cavla::CollisionChecker checker(panda(), map, 0.01);
    const auto goal = panda().inverse_kinematics(scene.X_BE_goal, scene.q_start);
    if (goal.status != cavla::IkStatus::kSolved || !checker.segment_collides(scene.q_start, goal.q)) continue;
    std::vector<Eigen::VectorXd> chain;
    for (int k = 1; k <= 8; ++k) chain.push_back(scene.q_start + (goal.q - scene.q_start) * (k / 8.0));
    const auto first = checker.path_collides(scene.q_start, chain);
    ASSERT_TRUE(first.has_value()) << "seed " << seed;
    // Every segment before it is free, and it is not.
    for (std::size_t i = 0; i < *first; ++i) {
      EXPECT_FALSE(checker.segment_collides(i == 0 ? scene.q_start : chain[i - 1], chain[i])) << i;
    }
    EXPECT_TRUE(checker.segment_collides(*first == 0 ? scene.q_start : chain[*first - 1], chain[*first]));
    // Staying where it is (at a free start) passes nothing.
    EXPECT_FALSE(checker.path_collides(scene.q_start, {scene.q_start, scene.q_start}).has_value());
    return;
  }
  FAIL() << "no scene blocked the straight way";
}

TEST(CollisionChecker, LeavesOutTheHandAndFingersWhenAskedButNoLinkOfTheArm) {
  const Eigen::VectorXd q = panda().rest_posture();
  const auto& capsules = panda().capsules();
  const auto placed = panda().placed_capsules(q);
  int end_effector = 0;
  for (std::size_t i = 0; i < capsules.size(); ++i) {
    const bool on_flange = capsules[i].link == "panda_hand" || capsules[i].link == "panda_leftfinger" ||
                           capsules[i].link == "panda_rightfinger";
    EXPECT_EQ(capsules[i].end_effector, on_flange) << capsules[i].link;
    end_effector += capsules[i].end_effector ? 1 : 0;
    // A point on this capsule's axis: every check sees it, except an arm-only check of a hand capsule.
    const auto map = cavla::OccupancyMap::from_points({0.5 * (placed[i].a_B + placed[i].b_B)}, 0.01);
    EXPECT_TRUE(cavla::CollisionChecker(panda(), map, 0.0).collides(q)) << capsules[i].link;
    if (!on_flange) {
      EXPECT_TRUE(cavla::CollisionChecker(panda(), map, 0.0, false).collides(q)) << capsules[i].link;
    }
  }
  EXPECT_EQ(end_effector, 4);  // the hand's two cylinders and the two fingers
  // Between the open fingers, where a grasped object sits, the arm-only check finds nothing.
  const Eigen::Vector3d tcp = panda().forward_kinematics(q).translation();
  const auto at_tcp = cavla::OccupancyMap::from_points({tcp + Eigen::Vector3d(0, 0, 0.01)}, 0.01);
  EXPECT_FALSE(cavla::CollisionChecker(panda(), at_tcp, 0.005, false).collides(q));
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
