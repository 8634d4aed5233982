#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_waypoints/errors.hpp>
#include <filesystem>
#include <fstream>
#include <random>

#include "common.hpp"

using cavla::IkStatus;
using cavla::test::panda;

namespace {

Eigen::VectorXd random_configuration(std::mt19937& rng, double margin = 0.2) {
  const auto& L = panda().limits();
  Eigen::VectorXd q(7);
  for (int i = 0; i < 7; ++i) {
    std::uniform_real_distribution<double> u(L.position_min_rad(i) + margin, L.position_max_rad(i) - margin);
    q(i) = u(rng);
  }
  return q;
}

}  // namespace

TEST(RobotModel, LoadsThePandaWithSevenJointsLimitsAndCapsules) {
  const auto& robot = panda();
  EXPECT_EQ(robot.num_joints(), 7);
  EXPECT_EQ(robot.joint_names().front(), "panda_joint1");
  EXPECT_DOUBLE_EQ(robot.limits().jerk_rad_s3(1), 3750.0);
  EXPECT_DOUBLE_EQ(robot.limits().position_max_rad(5), 3.7525);
  EXPECT_GE(robot.capsules().size(), 10u);
  // At q = 0 the flange is 0.333 + 0.316 + 0.384 - 0.107 high and 0.088 forward; the TCP
  // 0.1034 further along the flange axis (pointing down).
  const Eigen::Isometry3d X = robot.forward_kinematics(Eigen::VectorXd::Zero(7));
  EXPECT_NEAR(X.translation().x(), 0.088, 1e-9);
  EXPECT_NEAR(X.translation().z(), 0.333 + 0.316 + 0.384 - 0.107 - 0.1034, 1e-9);
  EXPECT_NEAR(X.linear().col(2).z(), -1.0, 1e-9);
}

TEST(RobotModel, JacobianMatchesFiniteDifferencesOnASeededSweep) {
  std::mt19937 rng(21);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd q = random_configuration(rng);
    const auto J = panda().jacobian(q);
    const Eigen::Isometry3d X = panda().forward_kinematics(q);
    for (int j = 0; j < 7; ++j) {
      Eigen::VectorXd qp = q;
      qp(j) += 1e-7;
      const Eigen::Isometry3d Xp = panda().forward_kinematics(qp);
      EXPECT_LT((J.block<3, 1>(3, j) - (Xp.translation() - X.translation()) / 1e-7).norm(), 1e-5);
      EXPECT_LT((J.block<3, 1>(0, j) - cavla::rotation_error(Xp.linear(), X.linear()) / 1e-7).norm(), 1e-5);
    }
  }
}

TEST(RobotModel, IkSolvesReachablePosesWithinLimitsFromTheRestPosture) {
  std::mt19937 rng(3);
  int solved = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::VectorXd q = random_configuration(rng, 0.3);
    const Eigen::Isometry3d target = panda().forward_kinematics(q);
    cavla::IkOptions o;
    o.seed = static_cast<std::uint64_t>(trial);
    const auto r = panda().inverse_kinematics(target, panda().rest_posture(), o);
    if (r.status != IkStatus::kSolved) continue;
    ++solved;
    EXPECT_TRUE(panda().within_position_limits(r.q));
    const Eigen::Isometry3d X = panda().forward_kinematics(r.q);
    EXPECT_LT((X.translation() - target.translation()).norm(), 1e-5);
    EXPECT_LT(cavla::rotation_error(target.linear(), X.linear()).norm(), 1e-4);
  }
  EXPECT_GE(solved, 38) << "IK with restarts should solve nearly every pose that is reachable by construction";
}

TEST(RobotModel, IkReturnsAStatusForAnUnreachablePose) {
  Eigen::Isometry3d far = panda().forward_kinematics(panda().rest_posture());
  far.translation() = Eigen::Vector3d(2.5, 0.0, 0.5);
  cavla::IkResult r;
  EXPECT_NO_THROW(r = panda().inverse_kinematics(far, panda().rest_posture()));
  EXPECT_EQ(r.status, IkStatus::kNotConverged);
  EXPECT_STREQ(cavla::to_string(r.status), "not_converged");
  EXPECT_GT(r.position_error_m, 1.0);
  EXPECT_TRUE(panda().within_position_limits(r.q));
  Eigen::Isometry3d nan_pose = far;
  nan_pose.translation().x() = NAN;
  EXPECT_THROW(panda().inverse_kinematics(nan_pose, panda().rest_posture()), cavla::WaypointsError);
}

TEST(RobotModel, RejectsALimitAtOrBelowZeroInTheYaml) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "robot_zero_limit";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(std::string(CAVLA_CONFIG_DIR) + "/robots/panda.urdf", dir / "panda.urdf",
                             std::filesystem::copy_options::overwrite_existing);
  std::ifstream in(std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  text.replace(text.find("velocity_rad_s: [2.175,"), 23, "velocity_rad_s: [0.0,");
  std::ofstream(dir / "panda.yaml") << text;
  try {
    cavla::RobotModel::load((dir / "panda.yaml").string());
    FAIL() << "expected a ConfigError";
  } catch (const cavla::ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("limits.velocity_rad_s"), std::string::npos) << msg;
    EXPECT_NE(msg.find("joint 1: value 0"), std::string::npos) << msg;
  }
}
