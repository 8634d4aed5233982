#include <gtest/gtest.h>

#include <cavla_waypoints/errors.hpp>
#include <cavla_waypoints/validator.hpp>

#include "common.hpp"

using cavla::test::panda;

namespace {

// A valid straight-line joint trajectory at rest-to-rest cubic timing.
cavla::Trajectory slow_trajectory() {
  cavla::Trajectory t;
  t.joint_names = panda().joint_names();
  const Eigen::VectorXd q0 = panda().rest_posture();
  for (int i = 0; i <= 200; ++i) {
    cavla::TrajectorySample s;
    s.t_s = 0.001 * i;
    const double u = i / 200.0;
    s.q = q0 + Eigen::VectorXd::Constant(7, 0.01 * (3 * u * u - 2 * u * u * u));
    s.dq = Eigen::VectorXd::Constant(7, 0.01 * (6 * u - 6 * u * u) / 0.2);
    s.ddq = Eigen::VectorXd::Constant(7, 0.01 * (6 - 12 * u) / 0.04);
    s.X_BE = panda().forward_kinematics(s.q);
    t.samples.push_back(s);
  }
  return t;
}

}  // namespace

TEST(TrajectoryValidator, AcceptsAValidTrajectory) {
  const auto t = slow_trajectory();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(7);
  const auto r =
      cavla::validate_trajectory(t, panda().limits(), cavla::JointStart{t.samples[0].q, zero, t.samples[0].ddq});
  EXPECT_TRUE(r.valid) << r.message();
  EXPECT_EQ(r.samples_checked, 201);
}

TEST(TrajectoryValidator, NamesTheFirstViolationWithJointTimeValueAndLimit) {
  auto t = slow_trajectory();
  t.samples[120].dq(2) = 2.5;  // joint 3 limit 2.175
  t.samples[150].dq(0) = 3.0;  // later: not the first
  const auto r = cavla::validate_trajectory(t, panda().limits());
  ASSERT_FALSE(r.valid);
  EXPECT_EQ(r.violation->quantity, "velocity");
  EXPECT_EQ(r.violation->joint, 2);
  EXPECT_NEAR(r.violation->time_s, 0.12, 1e-12);
  EXPECT_EQ(r.message(), "velocity of joint 3 at t = 0.12 s: 2.5 exceeds the limit 2.175");
}

TEST(TrajectoryValidator, RefusesNanJerkWorkspaceAndDiscontinuity) {
  auto t = slow_trajectory();
  t.samples[10].q(4) = NAN;
  EXPECT_EQ(cavla::validate_trajectory(t, panda().limits()).violation->quantity, "non_finite");
  t = slow_trajectory();
  t.samples[10].ddq(1) += 5.0;  // 5 rad/s^2 in 1 ms: jerk 5000 > 3750
  EXPECT_EQ(cavla::validate_trajectory(t, panda().limits()).violation->quantity, "jerk");
  t = slow_trajectory();
  t.samples[30].X_BE.translation().z() = -0.5;
  const auto w = cavla::validate_trajectory(t, panda().limits());
  EXPECT_EQ(w.violation->quantity, "workspace");
  EXPECT_EQ(w.violation->joint, 2);
  t = slow_trajectory();
  Eigen::VectorXd q = t.samples[0].q;
  q(6) += 0.01;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(7);
  const auto c = cavla::validate_trajectory(t, panda().limits(), cavla::JointStart{q, zero, t.samples[0].ddq});
  EXPECT_EQ(c.violation->quantity, "continuity_position");
  EXPECT_EQ(c.violation->joint, 6);
  EXPECT_FALSE(cavla::validate_trajectory(cavla::Trajectory{}, panda().limits()).valid);
}

TEST(ClampToWorkspace, MovesOnlyTargetsOutsideTheShrunkBoxAndKeepsTheirOrientation) {
  const cavla::Limits& L = panda().limits();
  cavla::ActionChunk chunk;
  chunk.period_s = 0.05;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const std::vector<Eigen::Vector3d> positions = {
      {0.5, 0.0, 0.2},                             // inside: untouched
      {0.5, 0.0, L.workspace_min_m.z() - 0.03},    // into the table
      {L.workspace_max_m.x() + 0.1, 0.0, 0.2},     // beyond the far wall
      {0.5, 0.0, L.workspace_min_m.z() + 0.002}};  // inside the box, within the margin
  for (std::size_t i = 0; i < positions.size(); ++i) {
    cavla::Waypoint w;
    w.time_from_start_s = 0.05 * (i + 1);
    w.X_BE = Eigen::Translation3d(positions[i]) * q;
    w.gripper = 0.5;
    chunk.waypoints.push_back(w);
  }
  EXPECT_EQ(cavla::clamp_to_workspace(chunk, L, 0.005), 3);
  EXPECT_TRUE(chunk.waypoints[0].X_BE.translation().isApprox(positions[0]));
  EXPECT_DOUBLE_EQ(chunk.waypoints[1].X_BE.translation().z(), L.workspace_min_m.z() + 0.005);
  EXPECT_DOUBLE_EQ(chunk.waypoints[1].X_BE.translation().x(), 0.5);
  EXPECT_DOUBLE_EQ(chunk.waypoints[2].X_BE.translation().x(), L.workspace_max_m.x() - 0.005);
  EXPECT_DOUBLE_EQ(chunk.waypoints[3].X_BE.translation().z(), L.workspace_min_m.z() + 0.005);
  for (const cavla::Waypoint& w : chunk.waypoints) {
    EXPECT_TRUE(Eigen::Quaterniond(w.X_BE.rotation()).isApprox(q));
    EXPECT_EQ(w.gripper, 0.5);
  }
  // Clamped once, nothing moves again.
  EXPECT_EQ(cavla::clamp_to_workspace(chunk, L, 0.005), 0);
}

TEST(ClampToWorkspace, RefusesANegativeMarginOrOneThatEmptiesTheBox) {
  cavla::ActionChunk chunk;
  EXPECT_THROW(cavla::clamp_to_workspace(chunk, panda().limits(), -0.001), cavla::WaypointsError);
  EXPECT_THROW(cavla::clamp_to_workspace(chunk, panda().limits(), 10.0), cavla::WaypointsError);
}
