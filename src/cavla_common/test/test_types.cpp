#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_common/json.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_common/types.hpp>
#include <cmath>
#include <random>

using cavla::InvalidArgument;

namespace {

template <typename F>
std::string invalid_message(F&& f) {
  try {
    f();
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected InvalidArgument";
  return "";
}

cavla::CameraModel test_camera() {
  cavla::CameraModel c;
  c.name = "cam";
  c.width = 256;
  c.height = 128;
  c.fx = 200.0;
  c.fy = 190.0;
  c.cx = 127.5;
  c.cy = 63.5;
  return c;
}

// Projects a camera-frame point to pixel coordinates with the camera's intrinsics.
Eigen::Vector2d project(const cavla::CameraModel& c, const Eigen::Vector3d& p_C) {
  return {c.fx * p_C.x() / p_C.z() + c.cx, c.fy * p_C.y() / p_C.z() + c.cy};
}

}  // namespace

TEST(Quaternion, NormalizesANearlyUnitQuaternionToUnitAndCanonicalSign) {
  const Eigen::Quaterniond q(-0.7072, 0.0, 0.7072, 0.0);  // norm 1.00014, w < 0
  const Eigen::Quaterniond r = cavla::checked_unit_quaternion(q, "test");
  EXPECT_NEAR(r.norm(), 1.0, 1e-12);
  EXPECT_GE(r.w(), 0.0);
  EXPECT_NEAR(r.angularDistance(q.normalized()), 0.0, 1e-9);
}

TEST(Quaternion, RefusesANonUnitQuaternionInAWaypointNamingTheRow) {
  Eigen::MatrixXd rows(3, 8);
  rows << 0.5, 0, 0.3, 1, 0, 0, 0, 0,  //
      0.5, 0, 0.3, 0.9, 0.1, 0, 0, 0,  // norm 0.9055: refused
      0.5, 0, 0.3, 1, 0, 0, 0, 1;
  const std::string msg = invalid_message([&] { cavla::ActionChunk::from_rows(rows, 0.05); });
  EXPECT_NE(msg.find("waypoint 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("quaternion norm 0.905"), std::string::npos) << msg;
}

TEST(Quaternion, RefusesNonFiniteComponentsAndGripperOutOfRange) {
  Eigen::VectorXd row(8);
  row << 0.5, 0, 0.3, NAN, 0, 0, 0, 0;
  EXPECT_NE(
      invalid_message([&] { cavla::Waypoint::from_row(row, 0.0, "row 4"); }).find("row 4: quaternion has a non-finite"),
      std::string::npos);
  row << 0.5, 0, 0.3, 1, 0, 0, 0, 1.5;
  EXPECT_NE(invalid_message([&] { cavla::Waypoint::from_row(row, 0.0, "row 4"); }).find("gripper = 1.5"),
            std::string::npos);
}

TEST(Rotation, ExpAndLogAreInversesOnASeededRandomSweep) {
  std::mt19937 rng(1234);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    if (axis.norm() < 1e-3) continue;
    // Angles up to just below pi, plus tiny ones to exercise the small-angle branch.
    const double angle = (i % 10 == 0) ? 1e-14 * (i + 1) : 3.14159 * std::abs(u(rng));
    const Eigen::Vector3d v = axis.normalized() * angle;
    const Eigen::Quaterniond q = cavla::quaternion_from_rotation_vector(v);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    const Eigen::Vector3d back = cavla::rotation_vector_from_quaternion(q);
    EXPECT_LT((back - v).norm(), 1e-9) << "angle " << angle;
  }
}

TEST(Rotation, LookAtGivesOpenCvAxes) {
  const Eigen::Isometry3d X = cavla::look_at({1, 0, 0}, {0, 0, 0});
  EXPECT_TRUE(X.linear().col(2).isApprox(Eigen::Vector3d(-1, 0, 0)));  // z forward
  EXPECT_TRUE(X.linear().col(1).isApprox(Eigen::Vector3d(0, 0, -1)));  // y down
  EXPECT_NEAR(X.linear().determinant(), 1.0, 1e-12);
  EXPECT_THROW(cavla::look_at({0, 0, 1}, {0, 0, 0}), InvalidArgument);
}

TEST(CameraModel, RejectsANanIntrinsicNamingTheCameraAndField) {
  auto c = test_camera();
  c.fx = NAN;
  EXPECT_NE(invalid_message([&] { c.validate(); }).find("camera 'cam' fx = nan"), std::string::npos);
  c = test_camera();
  c.depth_max_m = 0.01;
  EXPECT_NE(invalid_message([&] { c.validate(); }).find("depth_max_m"), std::string::npos);
}

TEST(CameraModel, ResizedIntrinsicsProjectToTheSameRelativePixel) {
  const auto c = test_camera();
  const auto r = c.resized(64, 32);
  const Eigen::Vector3d p(0.1, -0.05, 0.8);
  const Eigen::Vector2d a = project(c, p), b = project(r, p);
  // Pixel centres: u' + 0.5 = (u + 0.5) * scale.
  EXPECT_NEAR(b.x() + 0.5, (a.x() + 0.5) * 64.0 / 256.0, 1e-9);
  EXPECT_NEAR(b.y() + 0.5, (a.y() + 0.5) * 32.0 / 128.0, 1e-9);
}

TEST(CameraModel, CroppedIntrinsicsShiftThePrincipalPoint) {
  const auto c = test_camera();
  const auto k = c.cropped(64, 16, 128, 96);
  const Eigen::Vector3d p(0.02, 0.01, 1.0);
  EXPECT_NEAR(project(k, p).x(), project(c, p).x() - 64, 1e-9);
  EXPECT_NEAR(project(k, p).y(), project(c, p).y() - 16, 1e-9);
  EXPECT_THROW(c.cropped(200, 0, 100, 10), InvalidArgument);
}

TEST(CameraModel, JsonRoundTripPreservesEveryFieldAndRejectsNan) {
  auto c = test_camera();
  c.X_BC = cavla::look_at({1.2, 0.1, 0.7}, {0.5, 0, 0});
  c.X_EC = cavla::look_at({0, 0, 0}, {0, 0.1, 1}, Eigen::Vector3d::UnitX());
  const auto back = cavla::camera_from_json(cavla::to_json(c));
  EXPECT_EQ(back.name, c.name);
  EXPECT_EQ(back.width, c.width);
  EXPECT_DOUBLE_EQ(back.fx, c.fx);
  EXPECT_DOUBLE_EQ(back.cy, c.cy);
  EXPECT_TRUE(back.X_BC.isApprox(c.X_BC, 1e-12));
  ASSERT_TRUE(back.X_EC.has_value());
  EXPECT_TRUE(back.X_EC->isApprox(*c.X_EC, 1e-12));
  auto j = cavla::to_json(c);
  j["fy"] = NAN;  // nlohmann stores NaN as null
  EXPECT_NE(invalid_message([&] { cavla::camera_from_json(j); }).find("fy = nan"), std::string::npos);
}

namespace {
/// Five 1 ms samples of two joints, q = (i, -i).
cavla::Trajectory five_samples() {
  cavla::Trajectory traj;
  traj.joint_names = {"j1", "j2"};
  for (int i = 0; i < 5; ++i) {
    cavla::TrajectorySample s;
    s.t_s = 0.001 * i;
    s.q = Eigen::Vector2d(i, -i);
    s.dq = Eigen::Vector2d(1, -1);
    s.ddq = Eigen::Vector2d::Zero();
    traj.samples.push_back(s);
  }
  return traj;
}
}  // namespace

TEST(Trajectory, ConvertsToJointTrajectoryPointsKeepingTheLastSample) {
  cavla::Trajectory traj = five_samples();
  traj.validate();
  const auto pts = traj.to_joint_trajectory_points(3);
  ASSERT_EQ(pts.size(), 3u);  // samples 0, 3 and the last (4)
  EXPECT_DOUBLE_EQ(pts[2].time_from_start_s, 0.004);
  EXPECT_EQ(pts[1].positions, (std::vector<double>{3, -3}));
  traj.samples[2].t_s = 0.0005;  // out of order
  EXPECT_NE(invalid_message([&] { traj.validate(); }).find("trajectory sample 2 t_s"), std::string::npos);
}

TEST(Trajectory, RemainderStartsAtTheSampleInForceAndKeepsTheRestRetimed) {
  const cavla::Trajectory traj = five_samples();
  const cavla::Trajectory rest = traj.remainder(0.0025);  // between samples 2 and 3: 2 is in force
  ASSERT_EQ(rest.samples.size(), 3u);
  EXPECT_DOUBLE_EQ(rest.samples[0].t_s, 0.0);
  EXPECT_NEAR(rest.samples[2].t_s, 0.002, 1e-15);
  EXPECT_DOUBLE_EQ(rest.samples[0].q(0), 2.0);
  EXPECT_EQ(rest.joint_names, traj.joint_names);
  rest.validate();
  EXPECT_EQ(traj.remainder(0.0).samples.size(), 5u);
  const cavla::Trajectory past_end = traj.remainder(1.0);  // only the final setpoint is left
  ASSERT_EQ(past_end.samples.size(), 1u);
  EXPECT_DOUBLE_EQ(past_end.samples[0].t_s, 0.0);
  EXPECT_DOUBLE_EQ(past_end.samples[0].q(0), 4.0);
  EXPECT_NE(invalid_message([&] { traj.remainder(-0.1); }).find("elapsed_s = -0.1"), std::string::npos);
}
