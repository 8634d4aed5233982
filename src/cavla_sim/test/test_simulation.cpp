#include <gtest/gtest.h>

#include <cavla_sim/errors.hpp>
#include <cavla_sim/rollout.hpp>
#include <cmath>

#include "bench_fixture.hpp"

namespace {

using cavla::test::setup;

using cavla::test::min_jerk;

cavla::TaskSpec empty_table() { return cavla::parse_bddl(cavla::test::can_and_area_task(), "can.bddl"); }

}  // namespace

TEST(Simulation, HoldsThePostureWithNoCommand) {
  auto sim = cavla::test::simulation(empty_table());
  const Eigen::VectorXd q0 = sim->robot_state().q;
  sim->advance(1.0);
  EXPECT_NEAR(sim->time_s(), 1.0, 1e-9);
  EXPECT_LT((sim->robot_state().q - q0).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_NEAR(sim->robot_state().gripper_width_m, setup().robot.gripper_max_width_m(), 1e-3);
}

TEST(Simulation, TracksATrajectoryAtTheVelocityLimitsWithinTwoMillimetres) {
  auto sim = cavla::test::simulation(empty_table());
  const cavla::Limits& limits = setup().robot.limits();
  const Eigen::VectorXd q0 = sim->robot_state().q;
  // Every joint reaches 90% of its velocity limit at mid-course (minimum jerk peaks at 1.875 x
  // the mean speed); directions keep the arm clear of the table.
  const double T = 1.0;
  Eigen::VectorXd dq = 0.9 * limits.velocity_rad_s * T / 1.875;
  dq(1) = -std::min(dq(1), 0.9);
  dq(3) = std::min(dq(3), 0.9);
  const cavla::Trajectory traj = min_jerk(q0, dq, T);
  ASSERT_TRUE(sim->command_trajectory(traj).ok());
  double worst_mm = 0.0, peak_speed = 0.0;
  while (sim->time_s() < T + 0.2) {
    sim->step();
    const cavla::RobotState s = sim->robot_state();
    const Eigen::Isometry3d X_ref = setup().robot.forward_kinematics(sim->reference_q());
    worst_mm = std::max(worst_mm, 1e3 * (X_ref.translation() - s.X_BE.translation()).norm());
    peak_speed = std::max(peak_speed, (s.dq.array() / limits.velocity_rad_s.array()).abs().maxCoeff());
  }
  EXPECT_GT(peak_speed, 0.85);  // the test really ran near the limits
  EXPECT_LT(worst_mm, 2.0);
  EXPECT_FALSE(sim->trajectory_active());
  EXPECT_LT((sim->robot_state().q - (q0 + dq)).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Simulation, RefusesATrajectoryWithNanNamingTheSampleAndHolds) {
  auto sim = cavla::test::simulation(empty_table());
  const Eigen::VectorXd q0 = sim->robot_state().q;
  cavla::Trajectory traj = min_jerk(q0, Eigen::VectorXd::Constant(7, 0.3), 0.5);
  traj.samples[120].q(3) = std::nan("");
  const cavla::CommandResult r = sim->command_trajectory(traj);
  EXPECT_EQ(r.status, cavla::CommandStatus::kRefused);
  EXPECT_NE(r.message.find("120"), std::string::npos) << r.message;
  sim->advance(0.5);
  EXPECT_LT((sim->robot_state().q - q0).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Simulation, RefusesTrajectoriesThatStartAwayLeaveTheLimitsOrNameOtherJoints) {
  auto sim = cavla::test::simulation(empty_table());
  const Eigen::VectorXd q0 = sim->robot_state().q;
  const cavla::Trajectory away = min_jerk(q0 + Eigen::VectorXd::Constant(7, 0.2), Eigen::VectorXd::Zero(7), 0.2);
  EXPECT_NE(sim->command_trajectory(away).message.find("from the arm's measured position"), std::string::npos);
  Eigen::VectorXd far = Eigen::VectorXd::Zero(7);
  far(3) = 3.0;  // joint 4 beyond its upper limit
  EXPECT_NE(sim->command_trajectory(min_jerk(q0, far, 6.0)).message.find("panda_joint4 position"), std::string::npos);
  cavla::Trajectory renamed = min_jerk(q0, Eigen::VectorXd::Zero(7), 0.2);
  renamed.joint_names[0] = "shoulder";
  EXPECT_NE(sim->command_trajectory(renamed).message.find("joint names"), std::string::npos);
  EXPECT_EQ(sim->command_gripper(0.5).status, cavla::CommandStatus::kRefused);
  EXPECT_FALSE(sim->trajectory_active());
}

TEST(Simulation, ANewTrajectoryReplacesTheRunningOneFromTheCurrentTime) {
  auto sim = cavla::test::simulation(empty_table());
  const Eigen::VectorXd q0 = sim->robot_state().q;
  ASSERT_TRUE(sim->command_trajectory(min_jerk(q0, Eigen::VectorXd::Constant(7, 0.3), 2.0)).ok());
  sim->advance(0.3);
  // Take over at rest where the arm is now and go back to q0.
  const Eigen::VectorXd q1 = sim->robot_state().q;
  ASSERT_TRUE(sim->command_trajectory(min_jerk(q1, q0 - q1, 1.0)).ok());
  sim->advance(1.2);
  EXPECT_FALSE(sim->trajectory_active());
  EXPECT_LT((sim->robot_state().q - q0).cwiseAbs().maxCoeff(), 2e-3);
}

TEST(Simulation, GoalHoldsOnlyWhenTheObjectRestsInsideTheArea) {
  // The can starts inside the green area: once it has settled, the goal holds.
  const auto inside = cavla::parse_bddl(
      cavla::test::can_and_area_task("-0.105 -0.205 -0.095 -0.195", "-0.101 -0.201 -0.099 -0.199"), "in.bddl");
  auto sim = cavla::test::simulation(inside);
  sim->advance(0.3);
  cavla::GoalReport r = sim->evaluate_goals(inside);
  ASSERT_EQ(r.predicates.size(), 1u);
  EXPECT_EQ(r.predicates[0].atom, "(On soda_can_1 green_area_1)");
  EXPECT_TRUE(r.predicates[0].holds);
  EXPECT_TRUE(r.success);
  // Elsewhere on the table it does not.
  const auto outside = empty_table();
  auto sim2 = cavla::test::simulation(outside);
  sim2->advance(0.3);
  r = sim2->evaluate_goals(outside);
  EXPECT_FALSE(r.predicates[0].holds);
  EXPECT_TRUE(r.objects_at_rest);
  EXPECT_FALSE(r.success);
}

TEST(Simulation, RefusesGoalPredicatesItCannotEvaluate) {
  auto task = empty_table();
  task.goal.children[0].predicate = "Open";
  auto sim = cavla::test::simulation(empty_table());
  try {
    sim->evaluate_goals(task);
    FAIL() << "expected a SimError";
  } catch (const cavla::SimError& e) {
    EXPECT_NE(std::string(e.what()).find("(supported: a conjunction of (On OBJECT LOCATION) and (In OBJECT REGION))"),
              std::string::npos)
        << e.what();
  }
}

TEST(Simulation, RendersTheWristCameraFromTheHand) {
  auto sim = cavla::test::simulation(empty_table(), 1, true, 32);
  const cavla::RgbdFrame f = sim->render("eye_in_hand", 32, 32);
  const cavla::CameraModel c = sim->camera_model("eye_in_hand", 32, 32);
  // The camera rides on the TCP at its configured offset.
  const cavla::CameraModel& configured = setup().cameras[1];
  ASSERT_TRUE(configured.X_EC.has_value());
  const Eigen::Isometry3d X_BC = sim->robot_state().X_BE * *configured.X_EC;
  EXPECT_LT((c.X_BC.translation() - X_BC.translation()).norm(), 1e-6);
  EXPECT_LT((c.X_BC.linear() - X_BC.linear()).norm(), 1e-6);
  int valid = 0;
  for (float z : f.depth.data) valid += z > 0.0f;
  EXPECT_GT(valid, 32 * 32 / 2);
}

TEST(Simulation, ThrowsSimUnstableNamingTheTimeWhenThePhysicsBlowsUp) {
  // Gains far past what the time step can integrate: the computed torque diverges on the first move.
  cavla::SimulationOptions options;
  options.rendering = false;
  options.kp_1_s2 = 1e12;
  options.kd_1_s = 0.0;
  const cavla::Scene scene = cavla::build_scene(empty_table(), setup().catalog, setup().cameras, 1, &setup().robot);
  cavla::Simulation sim(scene, setup().robot, setup().robot.rest_posture(), options);
  Eigen::VectorXd dq = Eigen::VectorXd::Zero(7);
  dq(0) = 0.3;
  ASSERT_TRUE(sim.command_trajectory(min_jerk(sim.robot_state().q, dq, 1.0)).ok());
  try {
    sim.advance(1.0);
    FAIL() << "no instability at t = " << sim.time_s() << " s";
  } catch (const cavla::SimUnstable& e) {
    EXPECT_NE(std::string(e.what()).find("went unstable at t = "), std::string::npos) << e.what();
  }
}

namespace {
/// Sends one slow 2 s move at its first step, then asks for a hold at step `hold_at` (or never).
class MoveThenHold : public cavla::Policy {
 public:
  explicit MoveThenHold(int hold_at) : hold_at_(hold_at) {}
  std::string name() const override { return "move_then_hold"; }
  bool needs_images() const override { return false; }
  void reset(const cavla::TaskSpec&, const cavla::Simulation&) override { step_ = 0; }
  cavla::PolicyCommand act(const cavla::Observation& obs, const cavla::Simulation&) override {
    cavla::PolicyCommand cmd;
    if (step_ == 0) cmd.trajectory = min_jerk(obs.robot.q, Eigen::VectorXd::Constant(7, 0.3), 2.0);
    cmd.hold = step_ == hold_at_;
    ++step_;
    return cmd;
  }

 private:
  int hold_at_;
  int step_ = 0;
};

/// How far the arm moved from its start after a rollout of `steps` steps of `policy`.
double moved_rad(cavla::Policy& policy, int steps) {
  auto sim = cavla::test::simulation(empty_table());
  const Eigen::VectorXd q0 = sim->robot_state().q;
  cavla::RolloutOptions options;
  options.max_steps = steps;
  cavla::run_rollout(*sim, empty_table(), policy, options);
  return (sim->robot_state().q - q0).cwiseAbs().maxCoeff();
}
}  // namespace

TEST(Rollout, AHoldCommandStopsTheRunningTrajectoryWhereTheArmIs) {
  // 30 steps at 20 Hz = 1.5 s of the 2 s move: most of its 0.3 rad without a hold.
  MoveThenHold never(-1);
  EXPECT_GT(moved_rad(never, 30), 0.18);
  // A hold at step 4 (0.2 s in, under a hundredth of a radian) stops it there.
  MoveThenHold early(4);
  EXPECT_LT(moved_rad(early, 30), 0.05);
}
