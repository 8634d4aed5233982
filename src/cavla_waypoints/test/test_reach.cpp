#include <gtest/gtest.h>

#include <ompl/util/Console.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>

#include <cavla_common/logging.hpp>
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

/// The index of `link`'s capsule among the Panda's capsules.
std::size_t capsule_of(const std::string& link) {
  const auto& capsules = panda().capsules();
  std::size_t i = 0;
  while (i < capsules.size() && capsules[i].link != link) ++i;
  if (i == capsules.size()) throw std::runtime_error("the Panda model has no capsule on " + link);
  return i;
}
/// The forearm's (panda_link4) and the wrist's above the hand (panda_link7).
std::size_t forearm() { return capsule_of("panda_link4"); }
std::size_t wrist() { return capsule_of("panda_link7"); }

/// A chunk descending 8 cm from the rest posture, as to a grasp, and one voxel at the end of
/// its chained IK: the one of a grid around the wrist's capsule end `below` (or else above)
/// whose clearance from the arm is nearest `gap_m`. Returns the map and that clearance.
struct DescentBesideVoxel {
  Eigen::VectorXd q_start;
  cavla::ActionChunk chunk;
  cavla::OccupancyMap map;
  double gap_m = 0.0;
};
DescentBesideVoxel descent_beside_voxel(double gap_m, bool below) {
  const Eigen::VectorXd q0 = panda().rest_posture();
  cavla::ActionChunk chunk =
      cavla::test::min_jerk_chunk(panda().forward_kinematics(q0), Eigen::Vector3d(0.0, 0.0, -0.08));
  const Eigen::VectorXd q_end = cavla::chained_ik(panda(), q0, chunk).back();
  const cavla::PlacedCapsule c = panda().placed_capsules(q_end)[wrist()];
  const Eigen::Vector3d end = (c.a_B.z() < c.b_B.z()) == below ? c.a_B : c.b_B;
  std::optional<std::pair<Eigen::Vector3d, double>> best;
  for (int x = -10; x <= 10; ++x) {
    for (int y = -10; y <= 10; ++y) {
      for (int z = -10; z <= 10; ++z) {
        const Eigen::Vector3d centre = (((end / 0.01).array().floor() + Eigen::Array3d(x, y, z) + 0.5)).matrix() * 0.01;
        // Beside and below the wrist's lower end, or straight above its upper one.
        if (below ? centre.z() > end.z() - 0.005 : (centre - end).head<2>().norm() > 0.01 || centre.z() < end.z()) {
          continue;
        }
        const auto map = cavla::OccupancyMap::from_points({centre}, 0.01);
        const auto c_m = cavla::CollisionChecker(panda(), map, 0.01, false).clearance(q_end, 0.05);
        if (c_m && (!best || std::abs(*c_m - gap_m) < std::abs(best->second - gap_m)))
          best = std::make_pair(centre, *c_m);
      }
    }
  }
  if (!best) throw std::runtime_error("descent_beside_voxel: no voxel near the wrist");
  return {q0, chunk, cavla::OccupancyMap::from_points({best->first}, 0.01), best->second};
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

TEST(OccupancyMap, LeavesOutTheFingersClosedAsWellAsOpen) {
  // What the loop's camera saw of a closed gripper at rest: the fingertips between where the
  // open fingers would be. Left in the map, they blocked every way down of the arm's wrist.
  const Eigen::VectorXd q = panda().rest_posture();
  const auto& capsules = panda().capsules();
  const auto open = panda().placed_capsules(q, 1.0);
  const auto closed = panda().placed_capsules(q, 0.0);
  ASSERT_EQ(open.size(), capsules.size());
  std::vector<Eigen::Vector3d> on_fingers;
  int fingers = 0;
  for (std::size_t i = 0; i < capsules.size(); ++i) {
    if (capsules[i].opening_L.isZero()) {
      EXPECT_TRUE(open[i].a_B.isApprox(closed[i].a_B)) << capsules[i].link << " moves with the fingers";
      continue;
    }
    ++fingers;
    // The travel is the fingers' half of the gripper's width.
    EXPECT_NEAR((open[i].a_B - closed[i].a_B).norm(), 0.5 * panda().gripper_max_width_m(), 1e-9) << capsules[i].link;
    for (double t : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      for (double s : {0.0, 0.5, 1.0}) {
        const Eigen::Vector3d a = t * open[i].a_B + (1.0 - t) * closed[i].a_B;
        const Eigen::Vector3d b = t * open[i].b_B + (1.0 - t) * closed[i].b_B;
        on_fingers.push_back(a + s * (b - a));
      }
    }
  }
  ASSERT_EQ(fingers, 2) << "the Panda has two fingers";
  // Where the closed fingertips meet: farther than the padding from every capsule of the open
  // hand, so that only the closed fingers' own capsules leave it out.
  std::vector<Eigen::Vector3d> tips;
  for (std::size_t i = 0; i < capsules.size(); ++i) {
    if (!capsules[i].opening_L.isZero())
      tips.push_back(closed[i].a_B.z() < closed[i].b_B.z() ? closed[i].a_B : closed[i].b_B);
  }
  const Eigen::Vector3d meet = 0.5 * (tips[0] + tips[1]);
  for (const auto& c : open) {
    const Eigen::Vector3d ab = c.b_B - c.a_B;
    const double t = ab.squaredNorm() > 0 ? std::clamp((meet - c.a_B).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
    EXPECT_GT((meet - (c.a_B + t * ab)).norm(), c.radius_m + 0.03);
  }
  on_fingers.push_back(meet);
  const Eigen::Vector3d below = panda().forward_kinematics(q).translation() - Eigen::Vector3d(0, 0, 0.10);
  on_fingers.push_back(below);
  cavla::OccupancyStats stats;
  const auto map = cavla::OccupancyMap::from_points(on_fingers, 0.01, &panda(), &q, &stats);
  EXPECT_EQ(stats.robot_excluded, on_fingers.size() - 1);
  ASSERT_EQ(map.size(), 1u) << "10 cm below the fingertips is not the arm";
  EXPECT_LT((map.centers()[0] - below).norm(), 0.01);
  EXPECT_THROW(panda().placed_capsules(q, 1.5), cavla::WaypointsError);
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

TEST(CollisionChecker, ChecksEveryCapsuleAgainstTheWholeArmMapAndTheLinksAloneAgainstTheOther) {
  const Eigen::VectorXd q = panda().rest_posture();
  const auto& capsules = panda().capsules();
  const auto placed = panda().placed_capsules(q);
  const auto empty = cavla::OccupancyMap::from_points({}, 0.01);
  const auto is_hand = [&](const std::string& link) {
    for (const auto& c : capsules) {
      if (c.link == link) return c.end_effector;
    }
    return false;
  };
  for (std::size_t i = 0; i < capsules.size(); ++i) {
    // A point on this capsule's axis (the hand's also lies near the wrist's end).
    const auto on_axis = cavla::OccupancyMap::from_points({0.5 * (placed[i].a_B + placed[i].b_B)}, 0.02);
    // In the whole arm's map every capsule finds it, whether the hand is left out or not ...
    for (const bool hand : {false, true}) {
      EXPECT_TRUE(cavla::CollisionChecker(panda(), empty, 0.0, hand, &on_axis).collides(q)) << capsules[i].link;
    }
    // ... in the other, with the hand left out, only the links do.
    const auto in_link_map = cavla::CollisionChecker(panda(), on_axis, 0.0, false, &empty).first_contact(q);
    if (!capsules[i].end_effector) {
      EXPECT_TRUE(in_link_map.has_value()) << capsules[i].link;
    }
    if (in_link_map) {
      EXPECT_FALSE(is_hand(in_link_map->link)) << capsules[i].link << ": " << in_link_map->link;
    }
  }
  // Between the open fingers, where a grasped object sits, nothing is found in either map.
  const Eigen::Vector3d tcp = panda().forward_kinematics(q).translation();
  const auto at_tcp = cavla::OccupancyMap::from_points({tcp + Eigen::Vector3d(0, 0, 0.01)}, 0.01);
  EXPECT_FALSE(cavla::CollisionChecker(panda(), empty, 0.005, false, &at_tcp).collides(q));
  // Beside a finger, the whole arm's map finds the finger.
  const auto finger = placed[capsule_of("panda_leftfinger")];
  const auto by_finger = cavla::OccupancyMap::from_points({0.5 * (finger.a_B + finger.b_B)}, 0.01);
  const auto contact = cavla::CollisionChecker(panda(), empty, 0.0, false, &by_finger).first_contact(q);
  ASSERT_TRUE(contact.has_value());
  EXPECT_TRUE(is_hand(contact->link)) << contact->link;
}

TEST(CollisionChecker, SaysWhichLinkComesWithinPaddingOfWhichVoxelAndHowClose) {
  const Eigen::VectorXd q = panda().rest_posture();
  const auto placed = panda().placed_capsules(q);
  const auto& capsules = panda().capsules();
  // A point 3 cm off the surface of the forearm capsule, sideways from its axis (the forearm is
  // long: no other capsule is near its middle).
  const std::size_t i = forearm();
  const Eigen::Vector3d mid = 0.5 * (placed[i].a_B + placed[i].b_B);
  const Eigen::Vector3d side = (placed[i].b_B - placed[i].a_B).cross(Eigen::Vector3d::UnitZ()).normalized();
  const auto map = cavla::OccupancyMap::from_points({mid + (placed[i].radius_m + 0.03) * side}, 0.01);
  // 3 cm is more than 1 cm of padding plus the voxel's circumscribed radius (0.87 cm) ...
  EXPECT_FALSE(cavla::CollisionChecker(panda(), map, 0.01).first_contact(q).has_value());
  // ... and less than 3 cm of padding plus it.
  const auto contact = cavla::CollisionChecker(panda(), map, 0.03).first_contact(q);
  ASSERT_TRUE(contact.has_value());
  EXPECT_EQ(contact->link, capsules[i].link);
  EXPECT_LT((contact->p_B - map.centers().front()).norm(), 1e-12);
  // The clearance is to the voxel's centre, which is within half a diagonal of the point.
  EXPECT_NEAR(contact->clearance_m, 0.03, 0.5 * std::sqrt(3.0) * 0.01);
  EXPECT_NE(contact->to_string().find("link '" + capsules[i].link + "'"), std::string::npos) << contact->to_string();
  EXPECT_NE(contact->to_string().find(" cm from the voxel at ("), std::string::npos) << contact->to_string();
}

TEST(CollisionChecker, FindsAConfigurationCollidingAtAPaddingExactlyWhenItsClearanceIsWithinIt) {
  // Seeded sweep: random configurations among the boxes of random tabletops, at several paddings.
  std::mt19937_64 rng(7);
  int near = 0, free = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const auto scene = cavla::TabletopScene::random(panda(), seed);
    const auto map = cavla::OccupancyMap::from_points(scene.cloud_B, 0.01);
    const auto coarse = cavla::OccupancyMap::from_points(scene.cloud_B, 0.02);
    for (int k = 0; k < 40; ++k) {
      const auto& limits = panda().limits();
      Eigen::VectorXd q(limits.position_min_rad.size());
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        q[j] = std::uniform_real_distribution<double>(limits.position_min_rad[j], limits.position_max_rad[j])(rng);
      }
      // The hand checked with the links, left out, and left out with a coarser whole-arm map.
      for (const int mode : {0, 1, 2}) {
        const bool hand = mode == 0;
        const cavla::OccupancyMap* own = mode == 2 ? &coarse : nullptr;
        const cavla::CollisionChecker unpadded(panda(), map, 0.0, hand, own);
        for (const double padding_m : {0.0, 0.01, 0.03}) {
          const cavla::CollisionChecker checker(panda(), map, padding_m, hand, own);
          const auto c = unpadded.clearance(q, padding_m);
          ASSERT_EQ(checker.collides(q), c.has_value())
              << "seed " << seed << " k " << k << " padding " << padding_m << " mode " << mode;
          if (c) {
            EXPECT_LE(*c, padding_m + 1e-12);
            // The nearest: no padding below it finds a contact.
            EXPECT_FALSE(cavla::CollisionChecker(panda(), map, *c - 1e-6, hand, own).collides(q));
            ++near;
          } else {
            ++free;
          }
        }
      }
    }
  }
  EXPECT_GT(near, 0);
  EXPECT_GT(free, 0);
}

TEST(PaddingToGoal, KeepsThePaddingWhereTheGoalAllowsItAndOtherwiseTheGoalsOwnClearanceLessTheMargin) {
  const Eigen::VectorXd q = panda().rest_posture();
  const auto placed = panda().placed_capsules(q);
  const std::size_t i = forearm();
  const Eigen::Vector3d mid = 0.5 * (placed[i].a_B + placed[i].b_B);
  const double voxel_radius = 0.5 * std::sqrt(3.0) * 0.01;
  // One voxel near the forearm whose sphere's clearance from the arm (every capsule, as the
  // checker below) is nearest `gap`; that clearance is returned exactly.
  const auto clearance_of = [&](const Eigen::Vector3d& centre) {
    double c = std::numeric_limits<double>::infinity();
    for (const auto& p : placed) {
      const Eigen::Vector3d ab = p.b_B - p.a_B;
      const double t = std::clamp((centre - p.a_B).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      c = std::min(c, (centre - (p.a_B + t * ab)).norm() - p.radius_m - voxel_radius);
    }
    return c;
  };
  const auto at_gap = [&](double gap) {
    std::optional<std::pair<Eigen::Vector3d, double>> best;
    for (int x = -12; x <= 12; ++x) {
      for (int y = -12; y <= 12; ++y) {
        for (int z = -12; z <= 12; ++z) {
          const Eigen::Vector3d centre =
              (((mid / 0.01).array().floor() + Eigen::Array3d(x, y, z) + 0.5)).matrix() * 0.01;
          const double c = clearance_of(centre);
          if (!best || std::abs(c - gap) < std::abs(best->second - gap)) best = std::make_pair(centre, c);
        }
      }
    }
    return std::make_pair(cavla::OccupancyMap::from_points({best->first}, 0.01), best->second);
  };

  {  // far: the padding is kept
    const auto [map, gap] = at_gap(0.03);
    ASSERT_GT(gap, 0.01);
    const cavla::CollisionChecker checker(panda(), map, 0.01);
    EXPECT_EQ(cavla::padding_to_goal(checker, q, 0.01, 0.004, 0.002), std::optional<double>(0.01));
  }
  {  // within the padding but clear of the voxel: its own clearance less the margin
    const auto [map, gap] = at_gap(0.008);
    ASSERT_GT(gap, 0.006);
    ASSERT_LT(gap, 0.01);
    const cavla::CollisionChecker checker(panda(), map, 0.01);
    const auto padding = cavla::padding_to_goal(checker, q, 0.01, 0.004, 0.002);
    ASSERT_TRUE(padding.has_value());
    EXPECT_NEAR(*padding, gap - 0.002, 1e-9);
    // The goal is free at that padding, and a way at it keeps the margin at the goal.
    EXPECT_FALSE(cavla::CollisionChecker(panda(), map, *padding).collides(q));
    EXPECT_TRUE(checker.collides(q));
  }
  {  // too close to go to: none
    const auto [map, gap] = at_gap(0.003);
    ASSERT_LT(gap, 0.006);
    const cavla::CollisionChecker checker(panda(), map, 0.01);
    EXPECT_FALSE(cavla::padding_to_goal(checker, q, 0.01, 0.004, 0.002).has_value());
  }
  const auto [map, gap] = at_gap(0.03);
  const cavla::CollisionChecker checker(panda(), map, 0.01);
  EXPECT_THROW(cavla::padding_to_goal(checker, q, 0.01, 0.02, 0.002), cavla::WaypointsError);
  EXPECT_THROW(cavla::padding_to_goal(checker, q, 0.01, -0.001, 0.002), cavla::WaypointsError);
  EXPECT_THROW(cavla::padding_to_goal(checker, q, 0.01, 0.004, -0.002), cavla::WaypointsError);
}

TEST(FlooredChunk, RaisesTheEndByTheLeastStepThatGivesItTheClearanceAndLeavesWhatIsAboveTheFloor) {
  const DescentBesideVoxel d = descent_beside_voxel(-0.004, /*below=*/true);
  const cavla::CollisionChecker arm(panda(), d.map, 0.01, false);
  const std::vector<Eigen::VectorXd> targets = cavla::chained_ik(panda(), d.q_start, d.chunk);
  ASSERT_EQ(targets.size(), d.chunk.waypoints.size());
  // The premise: the end is too close to go to (closer than the least padding plus the margin).
  ASSERT_FALSE(cavla::padding_to_goal(arm, targets.back(), 0.01, 0.001, 0.002).has_value()) << d.gap_m;

  const auto floored = cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.001, 0.002);
  ASSERT_TRUE(floored.has_value());
  const double step = cavla::ChunkFloor{}.step_m;
  EXPECT_GT(floored->raise_m, 0.0);
  EXPECT_LE(floored->raise_m, cavla::ChunkFloor{}.max_raise_m + 1e-12);
  EXPECT_NEAR(std::remainder(floored->raise_m, step), 0.0, 1e-12);
  const double floor_z = d.chunk.waypoints.back().X_BE.translation().z() + floored->raise_m;
  ASSERT_EQ(floored->chunk.waypoints.size(), d.chunk.waypoints.size());
  for (std::size_t i = 0; i < d.chunk.waypoints.size(); ++i) {
    const cavla::Waypoint& given = d.chunk.waypoints[i];
    const cavla::Waypoint& got = floored->chunk.waypoints[i];
    EXPECT_NEAR(got.X_BE.translation().z(), std::max(given.X_BE.translation().z(), floor_z), 1e-12) << i;
    EXPECT_TRUE(got.X_BE.translation().head<2>().isApprox(given.X_BE.translation().head<2>())) << i;
    EXPECT_TRUE(got.X_BE.linear().isApprox(given.X_BE.linear())) << i;
    EXPECT_EQ(got.time_from_start_s, given.time_from_start_s) << i;
    EXPECT_EQ(got.gripper, given.gripper) << i;
  }
  // Its joint targets are the floored chunk's chained IK, and its end keeps the rule.
  const std::vector<Eigen::VectorXd> again = cavla::chained_ik(panda(), d.q_start, floored->chunk);
  ASSERT_EQ(floored->joint_targets.size(), again.size());
  for (std::size_t i = 0; i < again.size(); ++i) EXPECT_TRUE(floored->joint_targets[i].isApprox(again[i])) << i;
  EXPECT_EQ(cavla::padding_to_goal(arm, floored->joint_targets.back(), 0.01, 0.001, 0.002),
            std::optional<double>(floored->padding_m));
  // The least such floor: up to one step lower, none is (the voxel overlaps the wrist by about 4 mm,
  // more than one step's worth of rise).
  ASSERT_GT(floored->raise_m, step + 1e-12);
  EXPECT_FALSE(cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.001, 0.002,
                                    cavla::ChunkFloor{step, floored->raise_m - step})
                   .has_value());
}

TEST(FlooredChunk, FindsNoneUnderAnObstacleAboveAndRejectsAnEmptyChunkOrABadFloor) {
  const DescentBesideVoxel d = descent_beside_voxel(0.001, /*below=*/false);
  const cavla::CollisionChecker arm(panda(), d.map, 0.01, false);
  ASSERT_FALSE(cavla::padding_to_goal(arm, cavla::chained_ik(panda(), d.q_start, d.chunk).back(), 0.01, 0.001, 0.002)
                   .has_value())
      << d.gap_m;
  // Higher is closer still.
  EXPECT_FALSE(cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.001, 0.002).has_value());

  EXPECT_THROW(cavla::floored_chunk(panda(), arm, d.q_start, cavla::ActionChunk{}, 0.01, 0.001, 0.002),
               cavla::WaypointsError);
  EXPECT_THROW(cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.001, 0.002, cavla::ChunkFloor{0.0, 0.03}),
               cavla::WaypointsError);
  EXPECT_THROW(
      cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.001, 0.002, cavla::ChunkFloor{0.01, 0.005}),
      cavla::WaypointsError);
  EXPECT_THROW(cavla::floored_chunk(panda(), arm, d.q_start, d.chunk, 0.01, 0.02, 0.002), cavla::WaypointsError);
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

TEST(Reacher, TakesTheHandAroundWhatTheWholeArmMustNotTouch) {
  // The links' map empty and the hand left out of it: the straight way is taken through the
  // wall. With the wall as a whole-arm map, the hand goes around it too.
  int around = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const auto scene = cavla::TabletopScene::random(panda(), seed);
    const auto wall = cavla::OccupancyMap::from_points(scene.cloud_B, 0.02);
    const auto empty = cavla::OccupancyMap::from_points({}, 0.02);
    cavla::ReachRequest req;
    req.q_start = scene.q_start;
    req.X_BE_goal = scene.X_BE_goal;
    req.planning_budget_s = 2.0;
    req.check_end_effector = false;
    const auto unchecked = reacher().reach(req, empty);
    ASSERT_TRUE(unchecked.ok()) << cavla::to_string(unchecked.status) << ": " << unchecked.message;
    EXPECT_EQ(unchecked.status, ReachStatus::kDirect);
    const cavla::CollisionChecker hand(panda(), empty, 0.0, false, &wall);
    bool through = false;
    for (const auto& s : unchecked.trajectory.samples) through = through || hand.collides(s.q);
    if (!through) continue;  // the wall stands in no capsule's way in this scene
    req.whole_arm_obstacles = wall;
    const auto r = reacher().reach(req, empty);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << cavla::to_string(r.status) << ": " << r.message;
    EXPECT_EQ(r.status, ReachStatus::kPlanned);
    EXPECT_TRUE(r.collision_free);
    for (const auto& s : r.trajectory.samples) ASSERT_FALSE(hand.collides(s.q)) << "seed " << seed << " t " << s.t_s;
    ++around;
  }
  EXPECT_GE(around, 1) << "the wall should stand in the hand's straight way in some scene";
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
  const auto r = reacher().reach(req, blocked);
  EXPECT_EQ(r.status, ReachStatus::kStartInCollision);
  // The message names what is in the way (a link next to this one may be found first).
  EXPECT_NE(r.message.find("within padding of an obstacle: link 'panda_link"), std::string::npos) << r.message;
  const auto empty = cavla::OccupancyMap::from_points({}, 0.02);
  req.X_BE_goal.translation() = Eigen::Vector3d(2.0, 0.0, 0.3);
  EXPECT_EQ(reacher().reach(req, empty).status, ReachStatus::kGoalUnreachable);
  // A start a tracking overshoot left past a limit: said so, with the joint, before planning.
  req.X_BE_goal = scene.X_BE_goal;
  req.q_start(5) = panda().limits().position_max_rad(5) + 0.002;
  const auto past = reacher().reach(req, empty);
  EXPECT_EQ(past.status, ReachStatus::kStartOutOfLimits);
  EXPECT_STREQ(cavla::to_string(past.status), "start_out_of_limits");
  EXPECT_NE(past.message.find("past a joint limit: joint 6 at"), std::string::npos) << past.message;
}

TEST(Reacher, FindsAnotherElbowForAPoseWhoseFirstSolutionsCollideWhenGivenRandomIkStarts) {
  const Eigen::VectorXd q_start = panda().rest_posture();
  Eigen::Isometry3d X_goal = panda().forward_kinematics(q_start);
  X_goal.translation() += Eigen::Vector3d(0.15, 0.1, -0.25);
  const auto first = panda().inverse_kinematics(X_goal, q_start);
  ASSERT_EQ(first.status, cavla::IkStatus::kSolved);
  // An obstacle on the forearm of that solution, away from the arm at the start.
  std::size_t forearm = 0;
  while (panda().capsules()[forearm].link != "panda_link4") ++forearm;
  const auto placed = panda().placed_capsules(first.q)[forearm];
  const auto map = cavla::OccupancyMap::from_points({0.5 * (placed.a_B + placed.b_B)}, 0.01);
  ASSERT_FALSE(cavla::CollisionChecker(panda(), map, 0.01).collides(q_start));
  cavla::ReachRequest req;
  req.q_start = q_start;
  req.X_BE_goal = X_goal;
  req.planning_budget_s = 2.0;
  const auto refused = reacher().reach(req, map);
  ASSERT_EQ(refused.status, ReachStatus::kGoalInCollision) << refused.message;
  req.random_ik_starts = 12;
  const auto r = reacher().reach(req, map);
  ASSERT_TRUE(r.ok()) << cavla::to_string(r.status) << ": " << r.message;
  EXPECT_FALSE(cavla::CollisionChecker(panda(), map, 0.01).collides(r.q_goal));
  const Eigen::Isometry3d end = panda().forward_kinematics(r.trajectory.samples.back().q);
  EXPECT_LT((end.translation() - X_goal.translation()).norm(), 0.002);
  req.random_ik_starts = -1;
  EXPECT_THROW(reacher().reach(req, map), cavla::WaypointsError);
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

TEST(Reacher, SendsOmplsMessagesToTheDebugLogInsteadOfStderr) {
  (void)reacher();  // the first Reacher installs the handler
  const auto level = cavla::logger()->level();
  cavla::logger()->set_level(spdlog::level::info);
  testing::internal::CaptureStderr();
  OMPL_ERROR("RRTConnect: Unable to sample any valid states for goal tree (test %d)", 7);
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  cavla::logger()->set_level(spdlog::level::debug);
  testing::internal::CaptureStderr();
  OMPL_ERROR("RRTConnect: Unable to sample any valid states for goal tree (test %d)", 7);
  const std::string debug = testing::internal::GetCapturedStderr();
  cavla::logger()->set_level(level);
  EXPECT_NE(debug.find("OMPL error: RRTConnect: Unable to sample any valid states for goal tree (test 7)"),
            std::string::npos)
      << debug;
}
