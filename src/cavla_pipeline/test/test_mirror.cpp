// Training's mirrored samples (TrainingOptions::mirror_rate) against the robot's kinematics:
// cavla_core mirrors the Panda's joints without a robot model, so this checks that they reach
// the mirrored TCP pose.
#include <gtest/gtest.h>

#include <cavla_core/policy_config.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <random>

TEST(MirroredProprioception, HasJointsThatReachTheMirroredTcpPoseAcrossTheWorkspace) {
  const auto robot = cavla::RobotModel::load(CAVLA_CONFIG_DIR "/robots/panda.yaml");
  const Eigen::Matrix3d M = Eigen::Vector3d(1, -1, 1).asDiagonal();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) {  // seeded postures around the rest posture (q7 within its limits after mirroring)
    Eigen::VectorXd q = robot.rest_posture();
    for (int j = 0; j < 7; ++j) q(j) += 0.8 * u(rng);
    const Eigen::Isometry3d X_BE = robot.forward_kinematics(q);
    const auto mirrored = cavla::mirror_proprio(cavla::encode_proprio(X_BE, 0.04, q));
    const Eigen::VectorXd q_m = mirrored.tail<7>().cast<double>();
    const Eigen::Isometry3d X_m = robot.forward_kinematics(q_m);
    EXPECT_TRUE(X_m.translation().isApprox(M * X_BE.translation(), 1e-5)) << "posture " << i;
    EXPECT_TRUE(X_m.rotation().isApprox(M * X_BE.rotation() * M, 1e-5))
        << "posture " << i << ": the mirrored joints reach\n"
        << X_m.rotation() << "\nnot\n"
        << M * X_BE.rotation() * M;
    // And the pose numbers of the mirrored proprioception are those of that posture.
    EXPECT_TRUE(mirrored.head<9>().isApprox(cavla::encode_waypoint(X_m, 0.0).head<9>(), 1e-4f)) << "posture " << i;
  }
}
