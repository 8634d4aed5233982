// The controller side: validation of every message, interpolation, stopping and holding.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include "bridge_test_util.hpp"

namespace {

using cavla::JointTrajectoryPoint;

std::vector<JointTrajectoryPoint> line(const cavla::ControllerOptions& o, int points, double dt, double speed) {
  std::vector<JointTrajectoryPoint> out;
  for (int k = 0; k < points; ++k) {
    JointTrajectoryPoint p;
    p.time_from_start_s = k * dt;
    for (std::size_t j = 0; j < o.joint_names.size(); ++j) {
      p.positions.push_back(cavla::test::home()(static_cast<Eigen::Index>(j)) + speed * k * dt);
      p.velocities.push_back(speed);
      p.accelerations.push_back(0.0);
    }
    out.push_back(p);
  }
  return out;
}

/// Every joint from home: 2.5 rad/s^2 for 0.2 s, then 0.5 rad/s. State at time t_s.
void ramp_then_cruise(double t_s, cavla::TrajectorySample& x) {
  const double ramp = std::min(1.0, t_s / 0.2);
  x.dq = Eigen::VectorXd::Constant(7, 0.5 * ramp);
  x.ddq = Eigen::VectorXd::Constant(7, t_s < 0.2 ? 2.5 : 0.0);
  x.q = cavla::test::home() + Eigen::VectorXd::Constant(7, t_s < 0.2 ? 1.25 * t_s * t_s : 0.05 + 0.5 * (t_s - 0.2));
}

/// That motion from `from_s` on, `duration_s` long, at 1 kHz.
cavla::Trajectory ramp_then_cruise(double from_s, double duration_s) {
  cavla::Trajectory t;
  t.joint_names = cavla::test::panda_options().joint_names;
  for (int k = 0; k <= static_cast<int>(std::lround(duration_s * 1000.0)); ++k) {
    cavla::TrajectorySample x;
    x.t_s = 0.001 * k;
    ramp_then_cruise(from_s + x.t_s, x);
    t.samples.push_back(x);
  }
  return t;
}

/// Updates the controller 1 ms of its time per ms of wall time until `done` (at most 10 s).
template <class Done>
cavla::Setpoint update_until(cavla::ControllerEndpoint& controller, double& now, Done done) {
  cavla::Setpoint s = controller.update(now);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!done(s) && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    s = controller.update(now += 0.001);
  }
  return s;
}

}  // namespace

TEST(CheckJointTrajectory, RefusesNaNNamesTimeOrderLimitsAndOversizedInputWithAReason) {
  const cavla::ControllerOptions o = cavla::test::panda_options();
  const auto good = line(o, 5, 0.1, 0.2);
  EXPECT_FALSE(cavla::check_joint_trajectory(o.joint_names, good, o).has_value());

  auto nan = good;
  nan[2].positions[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(cavla::check_joint_trajectory(o.joint_names, nan, o)->find("point 2: position of panda_joint2"),
            std::string::npos);

  auto names = o.joint_names;
  names[6] = "fr3_joint7";
  EXPECT_NE(cavla::check_joint_trajectory(names, good, o)->find("do not match"), std::string::npos);

  auto order = good;
  order[3].time_from_start_s = order[2].time_from_start_s;
  EXPECT_NE(cavla::check_joint_trajectory(o.joint_names, order, o)->find("does not increase"), std::string::npos);

  auto fast = good;
  fast[1].velocities[0] = 3.0;  // limit 2.175
  EXPECT_NE(cavla::check_joint_trajectory(o.joint_names, fast, o)->find("velocity of panda_joint1"), std::string::npos);

  const auto jump = line(o, 5, 0.1, 5.0);  // positions 5 rad/s apart, velocities claim 5 too
  EXPECT_TRUE(cavla::check_joint_trajectory(o.joint_names, jump, o).has_value());

  cavla::ControllerOptions small = o;
  small.max_points = 4;
  EXPECT_NE(cavla::check_joint_trajectory(o.joint_names, good, small)->find("exceed the bound"), std::string::npos);

  // The controller's own order does not matter: names are matched.
  auto reversed_names = o.joint_names;
  auto reversed = good;
  std::reverse(reversed_names.begin(), reversed_names.end());
  for (auto& p : reversed) {
    std::reverse(p.positions.begin(), p.positions.end());
    std::reverse(p.velocities.begin(), p.velocities.end());
  }
  EXPECT_FALSE(cavla::check_joint_trajectory(reversed_names, reversed, o).has_value());
}

TEST(ControllerEndpoint, FollowsATrajectoryThenStopsWithinLimitsWhenUpdatesGoStale) {
  cavla::Participant policy_side(cavla::test::bridge_options("policy"));
  cavla::Participant robot_side(cavla::test::bridge_options("robot"));
  cavla::ControllerOptions o = cavla::test::panda_options();
  o.deadline_s = 0.1;
  cavla::ControllerEndpoint controller(robot_side, o, cavla::test::home());
  cavla::TrajectoryPublisher publisher(policy_side);
  ASSERT_TRUE(publisher.wait_for_subscribers(1, 10.0));

  // A 1 s move at 0.5 rad/s on every joint, starting at rest where the arm is.
  publisher.publish(ramp_then_cruise(0.0, 1.0), 10);

  // Controller time runs 1 ms per update; wait (in wall time) for the message to arrive.
  double now = 0.0;
  cavla::Setpoint s = update_until(controller, now,
                                   [](const cavla::Setpoint& x) { return x.mode == cavla::ControllerMode::kTracking; });
  ASSERT_EQ(s.mode, cavla::ControllerMode::kTracking);
  Eigen::VectorXd q_prev = s.q;
  double max_step = 0.0, max_acc = 0.0;
  bool stopped = false;
  for (int k = 0; k < 2000 && s.mode != cavla::ControllerMode::kHolding; ++k) {
    s = controller.update(now += 0.001);
    max_step = std::max(max_step, (s.q - q_prev).cwiseAbs().maxCoeff());
    max_acc = std::max(max_acc, (s.ddq.cwiseAbs().array() / o.ddq_max_rad_s2.array()).maxCoeff());
    stopped = stopped || s.mode == cavla::ControllerMode::kStopping;
    q_prev = s.q;
  }
  EXPECT_TRUE(stopped) << "no deceleration before the hold";
  EXPECT_EQ(s.mode, cavla::ControllerMode::kHolding);
  EXPECT_LT(s.dq.norm(), 1e-9);
  EXPECT_LE(max_step, 0.5 * 0.001 * 1.01) << "the setpoint jumped";
  EXPECT_LE(max_acc, 1.0001) << "braking exceeded an acceleration limit";
  bool stale = false;
  for (const auto& e : controller.events()) stale = stale || e.what == "stale";
  EXPECT_TRUE(stale) << "the stale input was not logged";
}

TEST(TrajectoryPublisher, InTheBackgroundChecksOnTheCallersThreadAndWritesWhatIsQueuedBeforeItGoes) {
  cavla::Participant policy_side(cavla::test::bridge_options("policy"));
  cavla::Participant robot_side(cavla::test::bridge_options("robot"));
  cavla::ControllerEndpoint controller(robot_side, cavla::test::panda_options(), cavla::test::home());
  {
    cavla::TrajectoryPublisher publisher(policy_side, {}, cavla::WriteMode::kBackground);
    ASSERT_TRUE(publisher.wait_for_subscribers(1, 10.0));
    EXPECT_THROW(publisher.publish(ramp_then_cruise(0.0, 1.0), 0), cavla::BridgeError);  // stride 0
    cavla::Trajectory unnamed = ramp_then_cruise(0.0, 1.0);
    unnamed.joint_names.clear();
    EXPECT_THROW(publisher.publish(unnamed, 10), cavla::BridgeError);
    publisher.publish(ramp_then_cruise(0.0, 1.0), 10);
  }  // gone at once: the queued trajectory still goes out
  double now = 0.0;
  const cavla::Setpoint s = update_until(
      controller, now, [](const cavla::Setpoint& x) { return x.mode == cavla::ControllerMode::kTracking; });
  EXPECT_EQ(s.mode, cavla::ControllerMode::kTracking);
}

TEST(ControllerEndpoint, RunsAStampedTrajectoryFromItsStampSoThatALateArrivalJoinsWithoutReplayingIt) {
  // The closed loop's case: the next trajectory is planned from the running one's state at the
  // stamp of the joint state it read, and arrives a step later. It must continue the motion
  // from where the setpoint is, not start over from its stamp's state.
  cavla::Participant policy_side(cavla::test::bridge_options("policy"));
  cavla::Participant robot_side(cavla::test::bridge_options("robot"));
  cavla::ControllerOptions o = cavla::test::panda_options();
  o.deadline_s = 0.0;  // this test sends nothing for a while
  cavla::ControllerEndpoint controller(robot_side, o, cavla::test::home());
  cavla::TrajectoryPublisher publisher(policy_side);
  ASSERT_TRUE(publisher.wait_for_subscribers(1, 10.0));
  double now = 0.0;
  publisher.publish(ramp_then_cruise(0.0, 3.0), 10);  // unstamped: from receipt
  update_until(controller, now, [](const cavla::Setpoint& x) { return x.mode == cavla::ControllerMode::kTracking; });
  ASSERT_EQ(controller.accepted(), 1u);
  const double origin = now;  // the first ran from here
  while (now < origin + 0.5) controller.update(now += 0.001);
  // The same motion from its state 50 ms ago.
  publisher.publish(ramp_then_cruise(0.45, 1.0), 10, origin + 0.45);
  double max_acc = 0.0;
  cavla::Setpoint s = update_until(controller, now, [&](const cavla::Setpoint& x) {
    max_acc = std::max(max_acc, x.ddq.cwiseAbs().maxCoeff());
    return controller.accepted() + controller.refused() >= 2;
  });
  ASSERT_EQ(controller.accepted(), 2u) << controller.events().back().cause;
  for (int k = 0; k < 100; ++k) {
    s = controller.update(now += 0.001);
    max_acc = std::max(max_acc, s.ddq.cwiseAbs().maxCoeff());
  }
  cavla::TrajectorySample expected;
  ramp_then_cruise(now - origin, expected);
  EXPECT_LT((s.q - expected.q).cwiseAbs().maxCoeff(), 1e-6) << "the motion restarted from the stamp's state";
  EXPECT_LT((s.dq - expected.dq).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(max_acc, 2.5 * 1.01) << "the join accelerated the setpoint beyond the motion's own 2.5 rad/s^2";

  // A stamp on another clock, and a trajectory over before it arrived: refused, with why.
  publisher.publish(ramp_then_cruise(0.0, 1.0), 10, now + 1e6);
  update_until(controller, now, [&](const cavla::Setpoint&) { return controller.refused() >= 1; });
  ASSERT_EQ(controller.refused(), 1u);
  EXPECT_NE(controller.events().back().cause.find("ahead of the controller's clock"), std::string::npos)
      << controller.events().back().cause;
  publisher.publish(ramp_then_cruise(now - origin - 0.5, 0.1), 10, now - 0.5);
  update_until(controller, now, [&](const cavla::Setpoint&) { return controller.refused() >= 2; });
  ASSERT_EQ(controller.refused(), 2u);
  bool said = false;
  for (const auto& e : controller.events()) said = said || e.cause.find("before it arrived") != std::string::npos;
  EXPECT_TRUE(said) << controller.events().back().cause;
}

TEST(ControllerEndpoint, RefusesABadTrajectoryAndKeepsHolding) {
  cavla::Participant policy_side(cavla::test::bridge_options("policy"));
  cavla::Participant robot_side(cavla::test::bridge_options("robot"));
  const cavla::ControllerOptions o = cavla::test::panda_options();
  cavla::ControllerEndpoint controller(robot_side, o, cavla::test::home());
  cavla::TrajectoryPublisher publisher(policy_side);
  ASSERT_TRUE(publisher.wait_for_subscribers(1, 10.0));
  cavla::Trajectory t;
  t.joint_names = o.joint_names;
  t.joint_names[0] = "elbow";  // a name the controller does not have
  for (int k = 0; k < 3; ++k) {
    cavla::TrajectorySample x;
    x.t_s = 0.1 * k;
    x.q = cavla::test::home();
    x.dq = x.ddq = Eigen::VectorXd::Zero(7);
    t.samples.push_back(x);
  }
  publisher.publish(t, 1);
  double now = 0.0;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (controller.refused() == 0 && std::chrono::steady_clock::now() < give_up) {
    controller.update(now += 0.001);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(controller.refused(), 1u);
  const cavla::Setpoint s = controller.update(now += 0.001);
  EXPECT_NE(s.mode, cavla::ControllerMode::kTracking);
  EXPECT_TRUE(s.q.isApprox(cavla::test::home()));
  EXPECT_NE(controller.events().back().cause.find("do not match"), std::string::npos);
}

TEST(ControllerEndpoint, PublishesTheFingersAfterTheArmAndThePolicySideReadsTheGripperWidthFromThem) {
  cavla::Participant policy_side(cavla::test::bridge_options("policy"));
  cavla::Participant robot_side(cavla::test::bridge_options("robot"));
  cavla::ControllerOptions o = cavla::test::panda_options();
  o.finger_joint_names = {"panda_finger_joint1", "panda_finger_joint2"};
  cavla::ControllerEndpoint controller(robot_side, o, cavla::test::home());
  cavla::StateSubscriber states(policy_side);
  cavla::RobotState s;
  s.stamp_s = 2.5;
  s.q = cavla::test::home();
  s.dq = Eigen::VectorXd::Constant(7, 0.1);
  s.gripper_width_m = 0.06;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (states.received() == 0 && std::chrono::steady_clock::now() < until) {
    controller.publish_state(s);  // until discovery has matched the two
    states.wait_for_message(0.05);
  }
  ASSERT_GT(states.received(), 0u);
  const std::vector<std::string> names = states.joint_names();
  ASSERT_EQ(names.size(), 9u);
  EXPECT_EQ(names[7], "panda_finger_joint1");
  EXPECT_NEAR(states.latest()->q(8), 0.03, 1e-12);
  const std::optional<cavla::RobotState> arm = states.latest_arm(o.joint_names, o.finger_joint_names);
  ASSERT_TRUE(arm.has_value());
  EXPECT_EQ(arm->q.size(), 7);
  EXPECT_TRUE(arm->q.isApprox(s.q));
  EXPECT_TRUE(arm->dq.isApprox(s.dq));
  EXPECT_NEAR(arm->gripper_width_m, 0.06, 1e-12);
  // The arm's joints in another order come back in the caller's order; a missing one is named.
  const std::vector<std::string> reversed(o.joint_names.rbegin(), o.joint_names.rend());
  EXPECT_NEAR(states.latest_arm(reversed, {})->q(0), s.q(6), 1e-12);
  try {
    states.latest_arm({"panda_joint8"}, {});
    FAIL();
  } catch (const cavla::BridgeError& e) {
    EXPECT_NE(std::string(e.what()).find("'panda_joint8'"), std::string::npos) << e.what();
  }
}
