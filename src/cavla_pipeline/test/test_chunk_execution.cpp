#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cmath>

#include "chunk_execution.hpp"

namespace cavla::cli {
namespace {

/// A trajectory of `duration_s` at 1 kHz, one joint moving linearly.
Trajectory trajectory_of(double duration_s) {
  Trajectory t;
  t.joint_names = {"j1"};
  const int n = static_cast<int>(duration_s * 1000.0 + 0.5);
  for (int i = 0; i <= n; ++i) {
    TrajectorySample s;
    s.t_s = i * 1e-3;
    s.q = Eigen::VectorXd::Constant(1, s.t_s);
    s.dq = Eigen::VectorXd::Ones(1);
    s.ddq = Eigen::VectorXd::Zero(1);
    t.samples.push_back(s);
  }
  return t;
}

constexpr double kPeriodS = 0.05;

TEST(ChunkExecution, PlansEveryStepInClosedLoop) {
  ChunkExecution e(Execution::kClosedLoop, kPeriodS);
  EXPECT_TRUE(e.plans(0.0));
  e.sent(trajectory_of(0.4), 10.0);
  for (double t = 10.0; t < 10.5; t += kPeriodS) EXPECT_TRUE(e.plans(t)) << t;
}

TEST(ChunkExecution, RunsAChunkToItsEndInOpenLoopAndPlansOnePeriodBeforeIt) {
  ChunkExecution e(Execution::kOpenLoop, kPeriodS);
  EXPECT_TRUE(e.plans(0.0));  // nothing runs yet
  e.sent(trajectory_of(0.4), 10.0);
  EXPECT_FALSE(e.plans(10.0));
  EXPECT_FALSE(e.plans(10.3));  // 0.1 s left: more than a period
  EXPECT_TRUE(e.plans(10.36));  // 0.04 s left: the next chunk starts from this one's state
  EXPECT_TRUE(e.plans(11.0));   // long over
}

TEST(ChunkExecution, PlansAgainAfterAHoldInOpenLoop) {
  ChunkExecution e(Execution::kOpenLoop, kPeriodS);
  e.sent(trajectory_of(0.4), 0.0);
  ASSERT_FALSE(e.plans(0.1));
  e.held();
  EXPECT_TRUE(e.plans(0.1));
  EXPECT_EQ(e.running(0.1), nullptr);
}

TEST(ChunkExecution, KeepsTheRunningTrajectoryAndItsStampForResendingUntilItEnds) {
  for (const Execution mode : {Execution::kClosedLoop, Execution::kOpenLoop}) {
    ChunkExecution e(mode, kPeriodS);
    EXPECT_EQ(e.running(0.0), nullptr) << to_string(mode);
    e.sent(trajectory_of(0.4), 2.0);
    const Trajectory* r = e.running(2.15);
    ASSERT_NE(r, nullptr) << to_string(mode);
    EXPECT_DOUBLE_EQ(r->duration_s(), 0.4);
    EXPECT_DOUBLE_EQ(e.running_stamp_s(), 2.0);
    EXPECT_EQ(e.running(2.41), nullptr) << "ended: the controller stops at its last sample";
    // A newer trajectory replaces it, with its own stamp.
    e.sent(trajectory_of(0.2), 2.1);
    ASSERT_NE(e.running(2.25), nullptr);
    EXPECT_DOUBLE_EQ(e.running(2.25)->duration_s(), 0.2);
    EXPECT_DOUBLE_EQ(e.running_stamp_s(), 2.1);
    EXPECT_EQ(e.running(2.31), nullptr);
  }
}

TEST(ChunkExecution, ParsesItsStringFormAndRefusesAnythingElseByName) {
  for (const Execution mode : {Execution::kClosedLoop, Execution::kEnsembled, Execution::kOpenLoop}) {
    EXPECT_EQ(parse_execution(to_string(mode)), mode);
  }
  try {
    parse_execution("half_open", "policy.execution");
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("policy.execution"), std::string::npos) << what;
    EXPECT_NE(what.find("'half_open'"), std::string::npos) << what;
  }
}

TEST(ChunkExecution, RefusesAPeriodThatIsNotPositive) {
  EXPECT_THROW(ChunkExecution(Execution::kOpenLoop, 0.0), InvalidArgument);
  EXPECT_THROW(ChunkExecution(Execution::kOpenLoop, -0.05), InvalidArgument);
  EXPECT_THROW(ChunkExecution(Execution::kClosedLoop, std::nan("")), InvalidArgument);
}

/// A chunk of K = 8 waypoints one period apart from `stamp_s`, whose TCP is at x = f(t) for the
/// absolute instant t, turned by `yaw_rad` about z, with the gripper at `gripper`.
template <class F>
ActionChunk chunk_at(double stamp_s, F x_of_t, double yaw_rad = 0.0, double gripper = 0.0) {
  ActionChunk c;
  c.period_s = kPeriodS;
  for (int k = 1; k <= 8; ++k) {
    Waypoint w;
    w.time_from_start_s = k * kPeriodS;
    w.X_BE.translation() = Eigen::Vector3d(x_of_t(stamp_s + w.time_from_start_s), 0.1, 0.3);
    w.X_BE.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    w.gripper = gripper;
    c.waypoints.push_back(w);
  }
  return c;
}

double yaw_of(const Waypoint& w) { return Eigen::AngleAxisd(w.X_BE.linear()).angle(); }

TEST(ChunkEnsemble, LeavesTheFirstChunkAsItIs) {
  ChunkEnsemble e;
  const ActionChunk c = chunk_at(
      1.0, [](double t) { return t; }, 0.3, 1.0);
  const ActionChunk b = e.blend(c, 1.0);
  ASSERT_EQ(b.waypoints.size(), c.waypoints.size());
  EXPECT_EQ(e.blended(), 0u);
  for (std::size_t k = 0; k < c.waypoints.size(); ++k) {
    EXPECT_TRUE(b.waypoints[k].X_BE.isApprox(c.waypoints[k].X_BE, 1e-12)) << k;
    EXPECT_DOUBLE_EQ(b.waypoints[k].gripper, 1.0);
    EXPECT_DOUBLE_EQ(b.waypoints[k].time_from_start_s, c.waypoints[k].time_from_start_s);
  }
}

TEST(ChunkEnsemble, AveragesWhatEveryEarlierChunkSaysOfTheSameInstant) {
  ChunkEnsemble e;  // equal weights
  e.blend(chunk_at(
              0.0, [](double) { return 1.0; }, 0.2, 0.0),
          0.0);
  const ActionChunk b = e.blend(chunk_at(
                                    kPeriodS, [](double) { return 2.0; }, 0.4, 1.0),
                                kPeriodS);
  EXPECT_EQ(e.blended(), 1u);
  // The first chunk covers the instants up to 0.4 s: all of the second's but its last.
  for (std::size_t k = 0; k + 1 < b.waypoints.size(); ++k) {
    EXPECT_NEAR(b.waypoints[k].X_BE.translation().x(), 1.5, 1e-9) << k;
    EXPECT_NEAR(yaw_of(b.waypoints[k]), 0.3, 1e-9) << k;
    EXPECT_NEAR(b.waypoints[k].gripper, 0.5, 1e-12) << k;
  }
  EXPECT_NEAR(b.waypoints.back().X_BE.translation().x(), 2.0, 1e-12);
  EXPECT_NEAR(yaw_of(b.waypoints.back()), 0.4, 1e-9);
  EXPECT_NEAR(b.waypoints.back().X_BE.translation().y(), 0.1, 1e-12);  // what all agree on stays
}

TEST(ChunkEnsemble, WeighsAnEarlierChunkLessByItsAge) {
  constexpr double kDecayPerS = 10.0;
  ChunkEnsemble e(kDecayPerS);
  e.blend(chunk_at(0.0, [](double) { return 0.0; }), 0.0);
  const ActionChunk b = e.blend(chunk_at(0.1, [](double) { return 1.0; }), 0.1);
  const double w = std::exp(-kDecayPerS * 0.1);
  EXPECT_NEAR(b.waypoints.front().X_BE.translation().x(), 1.0 / (1.0 + w), 1e-9);
}

TEST(ChunkEnsemble, InterpolatesEarlierChunksBetweenTheirWaypoints) {
  // Over DDS the stamps are not one period apart: the earlier chunk is read between waypoints.
  ChunkEnsemble e;
  e.blend(chunk_at(0.0, [](double t) { return t; }), 0.0);
  const ActionChunk b = e.blend(chunk_at(0.023, [](double t) { return t + 1.0; }), 0.023);
  for (std::size_t k = 0; k + 1 < b.waypoints.size(); ++k) {
    const double t = 0.023 + b.waypoints[k].time_from_start_s;
    EXPECT_NEAR(b.waypoints[k].X_BE.translation().x(), t + 0.5, 1e-9) << k;
  }
}

TEST(ChunkEnsemble, ForgetsEveryChunkWhenClearedOrWhenTimeGoesBack) {
  ChunkEnsemble e;
  e.blend(chunk_at(0.0, [](double) { return 1.0; }), 0.0);
  e.clear();
  EXPECT_NEAR(e.blend(chunk_at(0.05, [](double) { return 2.0; }), 0.05).waypoints.front().X_BE.translation().x(), 2.0,
              1e-12);
  EXPECT_EQ(e.blended(), 0u);
  // An earlier stamp (a new episode's clock) starts afresh too.
  EXPECT_NEAR(e.blend(chunk_at(0.0, [](double) { return 3.0; }), 0.0).waypoints.front().X_BE.translation().x(), 3.0,
              1e-12);
  EXPECT_EQ(e.blended(), 0u);
  // And a chunk that ended before the new stamp covers none of its instants.
  EXPECT_NEAR(e.blend(chunk_at(1.0, [](double) { return 4.0; }), 1.0).waypoints.front().X_BE.translation().x(), 4.0,
              1e-12);
  EXPECT_EQ(e.blended(), 0u);
}

TEST(ChunkEnsemble, KeepsRotationsUnitAndOnOneSideOfTheQuaternionSign) {
  ChunkEnsemble e;
  ActionChunk first = chunk_at(
      0.0, [](double) { return 0.0; }, 3.0);
  e.blend(first, 0.0);
  // 3.0 and -3.0 rad about z are 0.28 rad apart through pi: their mean is pi, not 0.
  const ActionChunk b = e.blend(chunk_at(
                                    kPeriodS, [](double) { return 0.0; }, -3.0),
                                kPeriodS);
  const Eigen::Matrix3d R = b.waypoints.front().X_BE.linear();
  EXPECT_NEAR((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-9);
  EXPECT_NEAR(yaw_of(b.waypoints.front()), M_PI, 1e-6);
}

TEST(ChunkEnsemble, RefusesANegativeDecay) {
  EXPECT_THROW(ChunkEnsemble(-1.0), InvalidArgument);
  EXPECT_THROW(ChunkEnsemble(std::nan("")), InvalidArgument);
}

TEST(ChunkExecution, PlansEveryStepWhenEnsembled) {
  ChunkExecution e(Execution::kEnsembled, kPeriodS);
  e.sent(trajectory_of(0.4), 0.0);
  EXPECT_TRUE(e.plans(0.05));
  EXPECT_EQ(execution_suffix(Execution::kEnsembled), " (ensembled)");
  EXPECT_EQ(execution_suffix(Execution::kClosedLoop), "");
}

/// Feeds `watch` the steps from `t0_s` to `t1_s` (s, 20 Hz) with the TCP at `p_of(t)`; returns
/// the stamps at which a stall began.
template <typename Position>
std::vector<double> watch_steps(StallWatch& watch, double t0_s, double t1_s, Position p_of, bool open = true) {
  std::vector<double> began;
  for (int i = 0; t0_s + i * kPeriodS <= t1_s + 1e-9; ++i) {
    const double t = t0_s + i * kPeriodS;
    watch.update(p_of(t), open, t);
    if (watch.began()) began.push_back(t);
  }
  return began;
}

TEST(StallWatch, TellsOnceWhenTheOpenHandHasStoodWithinItsRadiusForTheWholeTime) {
  StallWatch watch;  // 1 cm, 2 s
  const Eigen::Vector3d p_B(0.55, 0.06, 0.14);
  // A slow drift of 1 mm/s is standing still: 0.5 cm in the 5 s.
  const std::vector<double> began =
      watch_steps(watch, 0.0, 5.0, [&](double t) { return Eigen::Vector3d(p_B + Eigen::Vector3d(0.001 * t, 0, 0)); });
  ASSERT_EQ(began.size(), 1u);
  EXPECT_NEAR(began.front(), 2.0, 1e-9);
  EXPECT_NEAR(watch.still_s(), 5.0, 1e-9);
  EXPECT_TRUE(watch.anchor_B().isApprox(p_B));
}

TEST(StallWatch, CountsNothingWhileTheHandMovesOnOrHoldsAnObject) {
  StallWatch watch;
  // 5 cm/s: the TCP leaves the 1 cm radius every 0.2 s.
  EXPECT_TRUE(watch_steps(watch, 0.0, 10.0, [](double t) { return Eigen::Vector3d(0.4 + 0.05 * t, 0, 0.2); }).empty());
  EXPECT_LT(watch.still_s(), 0.25);
  // Closed (a grasp, a carried object): standing still is not a stall.
  const Eigen::Vector3d p_B(0.5, 0.1, 0.1);
  EXPECT_TRUE(watch_steps(
                  watch, 10.0, 20.0, [&](double) { return p_B; }, /*open=*/false)
                  .empty());
  EXPECT_EQ(watch.still_s(), 0.0);
}

TEST(StallWatch, TellsAgainOfAStallAtANewSpotAndAfterTheHandClosedAndOpened) {
  StallWatch watch;
  const Eigen::Vector3d a_B(0.5, 0.0, 0.1), b_B(0.5, 0.05, 0.1);
  EXPECT_EQ(watch_steps(watch, 0.0, 3.0, [&](double) { return a_B; }).size(), 1u);
  // Moved 5 cm: the stillness starts again there, and it is a second stall 2 s later.
  const std::vector<double> at_b = watch_steps(watch, 3.05, 6.0, [&](double) { return b_B; });
  ASSERT_EQ(at_b.size(), 1u);
  EXPECT_NEAR(at_b.front(), 5.05, 1e-9);
  // Closed for a step at the same spot, then open again: counted from the reopening.
  watch.update(b_B, false, 6.05);
  const std::vector<double> reopened = watch_steps(watch, 6.1, 9.0, [&](double) { return b_B; });
  ASSERT_EQ(reopened.size(), 1u);
  EXPECT_NEAR(reopened.front(), 8.1, 1e-9);
  watch.reset();
  EXPECT_EQ(watch.still_s(), 0.0);
  EXPECT_FALSE(watch.began());
}

TEST(StallWatch, RefusesLimitsThatAreNotPositive) {
  EXPECT_THROW(StallWatch(StallWatch::Limits{0.0, 2.0}), InvalidArgument);
  EXPECT_THROW(StallWatch(StallWatch::Limits{0.01, -1.0}), InvalidArgument);
  EXPECT_THROW(StallWatch(StallWatch::Limits{0.01, std::nan("")}), InvalidArgument);
}

}  // namespace
}  // namespace cavla::cli
