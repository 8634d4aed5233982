#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_waypoints/errors.hpp>
#include <cavla_waypoints/reference_path.hpp>
#include <cavla_waypoints/validator.hpp>
#include <limits>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include "common.hpp"

using cavla::SmoothingMode;
using cavla::SmoothingRequest;
using cavla::SmoothingStatus;
using cavla::WaypointsError;
using cavla::test::at_rest;
using cavla::test::min_jerk_chunk;
using cavla::test::panda;

namespace {

const cavla::WaypointSmoother& smoother() {
  static cavla::WaypointSmoother s(panda());
  return s;
}

cavla::JointStart joint_start(const cavla::SmoothingStart& s) { return {s.position, s.velocity, s.acceleration}; }

}  // namespace

TEST(WaypointSmoother, TracksAFeasibleChunkWithinTwoMillimetresAndOneDegree) {
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(panda().forward_kinematics(panda().rest_posture()), {0.05, -0.03, -0.04}, 8, 0.2);
  req.options.final_chunk = true;
  const auto r = smoother().smooth(req);
  ASSERT_EQ(r.status, SmoothingStatus::kSolved) << r.message;
  EXPECT_LE(r.max_position_error_m, 0.002);
  EXPECT_LE(r.max_rotation_error_rad, 1.0 * M_PI / 180.0);
  // 1 kHz samples over 0.4 s, ending at rest.
  EXPECT_EQ(r.trajectory.samples.size(), 401u);
  EXPECT_LT(r.trajectory.samples.back().dq.norm(), 1e-9);
  EXPECT_LT(r.trajectory.samples.back().ddq.norm(), 1e-6);
  const auto v = cavla::validate_trajectory(r.trajectory, panda().limits(), joint_start(req.current));
  EXPECT_TRUE(v.valid) << v.message();
}

TEST(WaypointSmoother, KeepsPositionVelocityAndAccelerationContinuousAcrossChunks) {
  // Closed-loop replanning: every policy period a new chunk, smoothed from the exact state of
  // the running trajectory at the hand-off, warm-started from the previous solution.
  const Eigen::VectorXd q0 = panda().rest_posture();
  const auto path = cavla::ReferencePath::random(panda().forward_kinematics(q0), 7);
  const double period_s = 0.05;
  SmoothingRequest req;
  req.current = at_rest(q0);
  req.chunk = path.chunk(0.0);
  cavla::SmoothingResult previous = smoother().smooth(req);
  ASSERT_TRUE(previous.ok()) << previous.message;
  for (int step = 1; step <= 6; ++step) {
    req.current = previous.state_at(period_s, 0.0);
    req.chunk = path.chunk(step * period_s);
    req.warm_start = previous.spline;
    req.warm_start_offset_s = period_s;
    const auto next = smoother().smooth(req);
    ASSERT_TRUE(next.ok()) << "step " << step << ": " << next.message;
    const auto& end_of_previous = previous.trajectory.samples[50];
    const auto& start_of_next = next.trajectory.samples.front();
    EXPECT_NEAR(end_of_previous.t_s, period_s, 1e-12);
    EXPECT_LT((end_of_previous.q - start_of_next.q).cwiseAbs().maxCoeff(), 1e-9) << step;
    EXPECT_LT((end_of_previous.dq - start_of_next.dq).cwiseAbs().maxCoeff(), 1e-9) << step;
    EXPECT_LT((end_of_previous.ddq - start_of_next.ddq).cwiseAbs().maxCoeff(), 1e-9) << step;
    EXPECT_TRUE(cavla::validate_trajectory(next.trajectory, panda().limits(), joint_start(req.current)).valid);
    EXPECT_LE(next.max_position_error_m, 0.002) << step;
    previous = next;
  }
}

TEST(WaypointSmoother, SlowsDownOrRefusesAChunkTooFastForTheLimits) {
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(X0, {0.35, 0.0, 0.0}, 4);  // 35 cm in 0.2 s from rest
  req.options.final_chunk = true;
  const auto r = smoother().smooth(req);
  ASSERT_NE(r.status, SmoothingStatus::kSolved);
  if (r.ok()) {
    EXPECT_EQ(r.status, SmoothingStatus::kSlowedDown);
    EXPECT_GT(r.time_scale, 1.0);
    EXPECT_NEAR(r.trajectory.duration_s(), 0.2 * r.time_scale, 0.051);
    EXPECT_TRUE(cavla::validate_trajectory(r.trajectory, panda().limits(), joint_start(req.current)).valid);
  } else {
    EXPECT_FALSE(r.message.empty());
  }
}

TEST(WaypointSmoother, AcceptsAWiderWaypointErrorWhenAskedAndStaysWithinTheLimits) {
  // 35 cm in 0.2 s from rest, with no slowing down allowed: missed by far under the default
  // 2 mm acceptance; a closed loop that accepts 40 cm gets the best trajectory the limits allow.
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(X0, {0.35, 0.0, 0.0}, 4);
  req.options.max_time_scale = 1.0;
  const auto strict = smoother().smooth(req);
  ASSERT_FALSE(strict.ok());
  EXPECT_NE(strict.message.find("missed by"), std::string::npos) << strict.message;
  req.options.max_waypoint_error_m = 0.4;
  req.options.max_waypoint_error_rad = 1.0;
  const auto loose = smoother().smooth(req);
  ASSERT_TRUE(loose.ok()) << loose.message;
  EXPECT_GT(loose.max_position_error_m, 0.002);
  EXPECT_LE(loose.max_position_error_m, 0.4);
  EXPECT_TRUE(cavla::validate_trajectory(loose.trajectory, panda().limits(), joint_start(req.current)).valid);
  req.options.max_waypoint_error_m = 0.0;
  EXPECT_THROW(smoother().smooth(req), WaypointsError);
}

TEST(WaypointSmoother, StretchesPastFourWhenAllowedAndStopsAtItsTimeBudget) {
  // 35 cm in 0.2 s from rest needs far more than x4 of its timing.
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(X0, {0.35, 0.0, 0.0}, 4);
  const auto x4 = smoother().smooth(req);
  ASSERT_FALSE(x4.ok());
  req.options.max_time_scale = 20.0;
  const auto x20 = smoother().smooth(req);
  ASSERT_TRUE(x20.ok()) << x20.message;
  EXPECT_EQ(x20.status, SmoothingStatus::kSlowedDown);
  EXPECT_GT(x20.time_scale, 4.0);
  EXPECT_LE(x20.time_scale, 20.0);
  EXPECT_LE(x20.max_position_error_m, 0.002);
  EXPECT_TRUE(cavla::validate_trajectory(x20.trajectory, panda().limits(), joint_start(req.current)).valid);
  // A budget already spent by the set-up: TimedOut, saying why, with no trajectory.
  req.options.time_budget_s = 1e-9;
  const auto late = smoother().smooth(req);
  EXPECT_EQ(late.status, SmoothingStatus::kTimedOut);
  EXPECT_STREQ(cavla::to_string(late.status), "timed_out");
  EXPECT_NE(late.message.find("time budget"), std::string::npos) << late.message;
  EXPECT_TRUE(late.trajectory.samples.empty());
}

TEST(WaypointSmoother, ReturnsItsIterateOnATimeoutFromWhichAWarmRetrySolves) {
  // The 35 cm chunk above needs several slowed-down attempts: 2 ms stops it part-way.
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(X0, {0.35, 0.0, 0.0}, 4);
  req.options.max_time_scale = 20.0;
  req.options.time_budget_s = 0.002;
  const auto cut = smoother().smooth(req);
  ASSERT_EQ(cut.status, SmoothingStatus::kTimedOut) << "solved within 2 ms: nothing to test";
  if (cut.iterations > 0) {  // Ipopt ran (else the set-up alone spent the budget)
    ASSERT_GT(cut.spline.control_points().rows(), 0);
    EXPECT_EQ(cut.spline.dim(), 7);
    req.warm_start = cut.spline;
    req.options.time_budget_s.reset();
    const auto retry = smoother().smooth(req);
    ASSERT_TRUE(retry.ok()) << retry.message;
    EXPECT_TRUE(cavla::validate_trajectory(retry.trajectory, panda().limits(), joint_start(req.current)).valid);
  }
}

TEST(WaypointSmoother, KeepsGripperEventTimes) {
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  req.chunk = min_jerk_chunk(panda().forward_kinematics(panda().rest_posture()), {0.02, 0.0, -0.02});
  for (size_t k = 5; k < 8; ++k) req.chunk.waypoints[k].gripper = 1.0;  // closes at t = 0.30 s
  const auto r = smoother().smooth(req);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.trajectory.samples[299].gripper, 0.0);
  EXPECT_EQ(r.trajectory.samples[300].gripper, 1.0);
}

TEST(WaypointSmoother, CartesianModeTracksWithinCartesianLimits) {
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  SmoothingRequest req;
  req.options.mode = SmoothingMode::kCartesian;
  req.current = SmoothingRequest::cartesian_state(X0, cavla::Vector6d::Zero());
  req.chunk = min_jerk_chunk(X0, {0.05, 0.04, -0.03}, 8, 0.3);
  req.options.final_chunk = true;
  const auto r = smoother().smooth(req);
  ASSERT_EQ(r.status, SmoothingStatus::kSolved) << r.message;
  EXPECT_LE(r.max_position_error_m, 0.002);
  EXPECT_LE(r.max_rotation_error_rad, M_PI / 180.0);
  EXPECT_TRUE(r.trajectory.joint_names.empty());
  EXPECT_TRUE(r.trajectory.samples.front().X_BE.isApprox(X0, 1e-9));
  EXPECT_TRUE(cavla::validate_trajectory(r.trajectory, panda().limits()).valid);
}

TEST(WaypointSmoother, RejectsBadInputWithAClearError) {
  SmoothingRequest req;
  req.current = at_rest(panda().rest_posture());
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  EXPECT_THROW(smoother().smooth(req), WaypointsError);  // empty chunk
  req.chunk = min_jerk_chunk(X0, {0.01, 0.0, 0.0});
  req.chunk.waypoints[3].X_BE.translation().y() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(smoother().smooth(req), WaypointsError);
  req.chunk = min_jerk_chunk(X0, {0.01, 0.0, 0.0});
  req.chunk.waypoints[4].time_from_start_s = req.chunk.waypoints[3].time_from_start_s;
  try {
    smoother().smooth(req);
    FAIL() << "expected WaypointsError";
  } catch (const WaypointsError& e) {
    EXPECT_NE(std::string(e.what()).find("waypoint 4 time_from_start_s"), std::string::npos) << e.what();
  }
  req.chunk = min_jerk_chunk(X0, {0.01, 0.0, 0.0});
  req.current.velocity(2) = NAN;
  EXPECT_THROW(smoother().smooth(req), WaypointsError);
  // A quaternion far from unit length is refused where chunks are made from rows.
  Eigen::MatrixXd rows(1, 8);
  rows << 0.5, 0, 0.5, 0.5, 0.5, 0, 0, 0;
  EXPECT_THROW(cavla::ActionChunk::from_rows(rows, 0.05), cavla::InvalidArgument);
}

TEST(WaypointSmoother, KeepsJointsTheAskedMarginInsideTheirLimitsOnceClearOfTheStart) {
  // The loop's case: the chunk presses joint 6 against its upper limit (IK saturates there) and
  // the arm is already 3 mrad from it. Without a margin the trajectory rides the limit, and
  // tracking error carries the arm past it.
  const int j = 5;
  const double hi = panda().limits().position_max_rad(j);
  Eigen::VectorXd q0 = panda().rest_posture();
  q0(j) = hi - 0.003;
  Eigen::VectorXd target = q0;
  target(j) = hi;
  SmoothingRequest req;
  req.current = at_rest(q0);
  for (int k = 1; k <= 8; ++k) {
    cavla::Waypoint w;
    w.time_from_start_s = 0.05 * k;
    w.X_BE = panda().forward_kinematics(target);
    req.chunk.waypoints.push_back(w);
    req.joint_targets.push_back(target);
  }
  req.chunk.period_s = 0.05;
  req.options.max_waypoint_error_m = 0.05;
  req.options.max_waypoint_error_rad = 0.35;
  // After the first three knot spans the curve depends on free control points only.
  const double clear_of_start_s = 3 * req.chunk.period_s / req.options.knots_per_waypoint;
  auto highest_after_start = [&](const cavla::SmoothingResult& r) {
    double q_max = -std::numeric_limits<double>::infinity();
    for (const auto& sample : r.trajectory.samples) {
      if (sample.t_s >= clear_of_start_s) q_max = std::max(q_max, sample.q(j));
    }
    return q_max;
  };
  const double margin_rad = 0.01;
  const auto riding = smoother().smooth(req);
  ASSERT_TRUE(riding.ok()) << riding.message;
  EXPECT_GT(highest_after_start(riding), hi - margin_rad) << "without a margin the limit is ridden";
  req.options.position_margin_rad = margin_rad;
  const auto inside = smoother().smooth(req);
  ASSERT_TRUE(inside.ok()) << inside.message;
  EXPECT_LE(highest_after_start(inside), hi - margin_rad + 1e-9);
  EXPECT_DOUBLE_EQ(inside.trajectory.samples.front().q(j), q0(j));  // the start is kept
  const auto v = cavla::validate_trajectory(inside.trajectory, panda().limits(), joint_start(req.current));
  EXPECT_TRUE(v.valid) << v.message();
  // A margin that leaves no room in some joint's range is misuse.
  for (double bad : {-0.01, 2.0, std::numeric_limits<double>::quiet_NaN()}) {
    req.options.position_margin_rad = bad;
    try {
      smoother().smooth(req);
      FAIL() << "margin " << bad << " was accepted";
    } catch (const WaypointsError& e) {
      EXPECT_NE(std::string(e.what()).find("position_margin_rad"), std::string::npos) << e.what();
    }
  }
}

// Property sweep in the style of OMPL's StateSpaceTest: for both modes and seeded random
// chunks, the start is kept exactly and the result is either valid or refused with a reason.
TEST(WaypointSmoother, PropertySweepKeepsStartsAndNeverReturnsAnInvalidTrajectory) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int accepted = 0;
  for (SmoothingMode mode : {SmoothingMode::kJoint, SmoothingMode::kCartesian}) {
    for (int trial = 0; trial < 12; ++trial) {
      Eigen::VectorXd q = panda().rest_posture();
      for (int i = 0; i < 7; ++i) q(i) += 0.3 * u(rng);
      const Eigen::Isometry3d X0 = panda().forward_kinematics(q);
      const double reach = trial < 8 ? 0.05 : 0.4;  // some chunks beyond the limits
      SmoothingRequest req;
      req.options.mode = mode;
      req.options.final_chunk = trial % 2 == 0;
      req.current =
          mode == SmoothingMode::kJoint ? at_rest(q) : SmoothingRequest::cartesian_state(X0, cavla::Vector6d::Zero());
      req.chunk = min_jerk_chunk(X0, reach * Eigen::Vector3d(u(rng), u(rng), u(rng)), 8, 0.3 * u(rng));
      const auto r = smoother().smooth(req);
      if (!r.ok()) {
        EXPECT_FALSE(r.message.empty());
        continue;
      }
      ++accepted;
      const auto& s0 = r.trajectory.samples.front();
      if (mode == SmoothingMode::kJoint) {
        EXPECT_LT((s0.q - q).norm(), 1e-9);
        EXPECT_LT(s0.dq.norm(), 1e-9);
      } else {
        EXPECT_TRUE(s0.X_BE.isApprox(X0, 1e-9));
      }
      const auto v = cavla::validate_trajectory(
          r.trajectory, panda().limits(),
          mode == SmoothingMode::kJoint ? std::optional<cavla::JointStart>(joint_start(req.current)) : std::nullopt);
      EXPECT_TRUE(v.valid) << cavla::to_string(mode) << " trial " << trial << ": " << v.message();
    }
  }
  EXPECT_GE(accepted, 16);
}

TEST(WaypointSmoother, SolvesJointTargetChunksFromAStandstillToTheSameOptimumColdOrWarm) {
  // The loop's case after a hold: the arm at rest, the policy's chunk already moving at
  // demonstration speed and two periods ahead, tracked through joint targets (a convex QP).
  // Cold, Mehrotra's method takes every limit row at once; warm-started from a still spline,
  // the monotone barrier screens them. Both must find the same optimum within the limits.
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> u(-1.0, 1.0), t(0.2, 2.0);
  cavla::IkOptions ik;
  ik.restarts = 0;
  std::vector<int> cold_iterations, warm_iterations;
  for (int trial = 0; trial < 12; ++trial) {
    Eigen::VectorXd q0 = panda().rest_posture();
    for (int i = 0; i < 7; ++i) q0(i) += 0.3 * u(rng);
    const auto path = cavla::ReferencePath::random(panda().forward_kinematics(q0), 500 + trial);
    const double t0 = t(rng);
    const Eigen::VectorXd q = panda().inverse_kinematics(path.pose(t0), q0, ik).q;
    SmoothingRequest req;
    req.current = at_rest(q);
    req.chunk = path.chunk(t0 + 0.1);
    req.joint_targets = cavla::chained_ik(panda(), q, req.chunk);
    req.options.monotone_barrier = true;
    req.options.max_waypoint_error_m = 0.05;
    req.options.max_waypoint_error_rad = 0.35;
    const auto cold = smoother().smooth(req);
    ASSERT_TRUE(cold.ok()) << "trial " << trial << ": " << cold.message;
    cold_iterations.push_back(cold.iterations);
    EXPECT_TRUE(cavla::validate_trajectory(cold.trajectory, panda().limits(), joint_start(req.current)).valid)
        << "trial " << trial;
    req.warm_start = cavla::CubicBSpline(Eigen::MatrixXd(q.transpose().replicate(4, 1)), req.chunk.period_s);
    const auto warm = smoother().smooth(req);
    ASSERT_TRUE(warm.ok()) << "trial " << trial << ": " << warm.message;
    warm_iterations.push_back(warm.iterations);
    ASSERT_EQ(warm.time_scale, cold.time_scale) << "trial " << trial;
    double gap_rad = 0.0;
    for (double s = 0.0; s <= cold.trajectory.duration_s(); s += 0.01) {
      gap_rad = std::max(gap_rad, (cold.spline.evaluate(s).position - warm.spline.evaluate(s).position).norm());
    }
    EXPECT_LT(gap_rad, 1e-3) << "trial " << trial << ": cold and warm optima differ";
  }
  // Why cold QPs take Mehrotra's method: fewer iterations than the monotone barrier (a count,
  // not a timing).
  int cold_total = 0, warm_total = 0;
  for (size_t i = 0; i < cold_iterations.size(); ++i) {
    cold_total += cold_iterations[i];
    warm_total += warm_iterations[i];
  }
  EXPECT_LT(cold_total, warm_total) << "Ipopt iterations over 12 chunks (246 against 343 when written)";
}

namespace {

/// The loop's request after a hold: the arm at `q0` (moving at `dq0`), the chunk of a seeded
/// reference path from `ahead_s` on, tracked through chained IK targets.
SmoothingRequest loop_request(const Eigen::VectorXd& q0, const Eigen::VectorXd& dq0, unsigned path_seed, double t0,
                              double ahead_s) {
  const auto path = cavla::ReferencePath::random(panda().forward_kinematics(q0), path_seed);
  SmoothingRequest req;
  req.current = SmoothingRequest::joint_state(q0, dq0, Eigen::VectorXd::Zero(7));
  req.chunk = path.chunk(t0 + ahead_s);
  req.joint_targets = cavla::chained_ik(panda(), q0, req.chunk);
  req.options.max_time_scale = 20.0;
  req.options.position_margin_rad = 0.01;
  return req;
}

}  // namespace

TEST(WaypointSmoother, FollowsJointTargetsWithinEveryLimitAndEndsAtRestOnTheLast) {
  // The loop's fallback when smoothing runs out of time with nothing left to run: seeded
  // starts at rest and moving, chunks up to half a second ahead of the arm.
  std::mt19937 rng(78);
  std::uniform_real_distribution<double> u(-1.0, 1.0), t(0.2, 2.0), ahead(0.0, 0.5);
  int slowed = 0;
  for (int trial = 0; trial < 30; ++trial) {
    Eigen::VectorXd q0 = panda().rest_posture(), dq0 = Eigen::VectorXd::Zero(7);
    for (int i = 0; i < 7; ++i) q0(i) += 0.3 * u(rng);
    if (trial % 3 == 2) {
      for (int i = 0; i < 7; ++i) dq0(i) = 0.2 * u(rng);
    }
    const SmoothingRequest req = loop_request(q0, dq0, 900 + static_cast<unsigned>(trial), t(rng), ahead(rng));
    const auto r = smoother().follow_targets(req);
    ASSERT_TRUE(r.ok()) << "trial " << trial << ": " << r.message;
    slowed += r.status == SmoothingStatus::kSlowedDown;
    EXPECT_EQ(r.iterations, 0);
    const auto v = cavla::validate_trajectory(r.trajectory, panda().limits(), joint_start(req.current));
    EXPECT_TRUE(v.valid) << "trial " << trial << ": " << v.message();
    const auto& end = r.trajectory.samples.back();
    EXPECT_LT((end.q - req.joint_targets.back()).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_LT(end.dq.norm(), 1e-9) << "trial " << trial;
    EXPECT_LT(end.ddq.norm(), 1e-6) << "trial " << trial;
    // Hand-off: the spline's state at a period is where the trajectory's sample says.
    const auto at = r.state_at(0.05, 0.0);
    EXPECT_LT((at.position - r.trajectory.samples[50].q).norm(), 1e-9) << "trial " << trial;
  }
  EXPECT_GT(slowed, 0) << "no chunk needed a slower timing: the sweep does not reach the limits";
}

TEST(WaypointSmoother, FollowsTargetsSlowerWhenTheChunksTimingIsTooFastAndRefusesBeyondItsStretch) {
  const Eigen::VectorXd q0 = panda().rest_posture();
  SmoothingRequest req;
  req.current = at_rest(q0);
  req.chunk = min_jerk_chunk(panda().forward_kinematics(q0), {0.0, 0.0, 0.0}, 4);
  for (int k = 0; k < 4; ++k) {  // joint 1 by 0.25 rad per 50 ms: 5 rad/s, past its 2.175
    Eigen::VectorXd q = q0;
    q(0) += 0.25 * (k + 1);
    req.joint_targets.push_back(q);
  }
  req.options.max_time_scale = 20.0;
  const auto slow = smoother().follow_targets(req);
  ASSERT_EQ(slow.status, SmoothingStatus::kSlowedDown) << slow.message;
  EXPECT_GT(slow.time_scale, 2.0);
  EXPECT_TRUE(cavla::validate_trajectory(slow.trajectory, panda().limits(), joint_start(req.current)).valid);
  req.options.max_time_scale = 1.5;
  const auto refused = smoother().follow_targets(req);
  EXPECT_EQ(refused.status, SmoothingStatus::kInfeasible);
  EXPECT_NE(refused.message.find("of joint 1"), std::string::npos) << refused.message;
  EXPECT_TRUE(refused.trajectory.samples.empty());
  req.joint_targets.clear();
  EXPECT_THROW(smoother().follow_targets(req), WaypointsError);
}

TEST(WaypointSmoother, SolvesInTwoThreadsAtOnce) {
  // MUMPS, Ipopt's linear solver here, keeps global state: two smoothers solving at once (the
  // loop's OMPL reach on its worker thread, the expert taking over on the main one) crashed in
  // it. Each thread has its own smoother; every solve must succeed. Each thread also replaces
  // its smoother every few solves: destroying one frees its MUMPS instance, which crashed
  // ("double free or corruption") while the other thread solved.
  const auto solve_many = [](int thread, std::vector<SmoothingStatus>& out) {
    std::optional<cavla::WaypointSmoother> own;
    std::mt19937 rng(static_cast<unsigned>(17 + thread));
    std::uniform_real_distribution<double> d(-0.04, 0.04);
    for (int i = 0; i < 40; ++i) {
      if (i % 4 == thread * 2) own.reset();  // the threads' replacements fall between each other's
      if (!own) own.emplace(panda());
      SmoothingRequest req;
      req.current = at_rest(panda().rest_posture());
      req.chunk = min_jerk_chunk(panda().forward_kinematics(panda().rest_posture()), {d(rng), d(rng), d(rng)}, 8, 0.2);
      req.options.final_chunk = true;
      out.push_back(own->smooth(req).status);
    }
  };
  std::vector<SmoothingStatus> a, b;
  std::thread first(solve_many, 0, std::ref(a));
  solve_many(1, b);
  first.join();
  ASSERT_EQ(a.size(), 40u);
  ASSERT_EQ(b.size(), 40u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i], SmoothingStatus::kSolved) << "thread 0, solve " << i;
    EXPECT_EQ(b[i], SmoothingStatus::kSolved) << "thread 1, solve " << i;
  }
}
