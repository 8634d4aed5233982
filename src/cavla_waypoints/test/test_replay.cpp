#include <gtest/gtest.h>

#include <cavla_common/episode.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_waypoints/errors.hpp>
#include <cavla_waypoints/replay.hpp>
#include <cavla_waypoints/validator.hpp>
#include <filesystem>

#include "common.hpp"

using cavla::test::panda;

namespace {

// A minimum-jerk pick-and-place path of the TCP sampled at 20 Hz, written with the episode
// writer the way a recorded demonstration would be.
std::string write_pick_place_episode() {
  const Eigen::Isometry3d X0 = panda().forward_kinematics(panda().rest_posture());
  const Eigen::Vector3d keys[] = {X0.translation(),   {0.55, -0.1, 0.25}, {0.55, -0.1, 0.12}, {0.55, -0.1, 0.12},
                                  {0.55, -0.1, 0.25}, {0.5, 0.15, 0.25},  {0.5, 0.15, 0.14},  {0.5, 0.15, 0.14}};
  const bool closed[] = {false, false, false, true, true, true, true, false};
  const int steps[] = {0, 20, 14, 6, 14, 20, 14, 6};
  std::vector<Eigen::Vector3d> p;
  std::vector<double> g;
  p.push_back(keys[0]);
  g.push_back(0.0);
  for (int k = 1; k < 8; ++k) {
    for (int s = 1; s <= steps[k]; ++s) {
      const double u = static_cast<double>(s) / steps[k], h = u * u * u * (10 - 15 * u + 6 * u * u);
      p.push_back(keys[k - 1] + h * (keys[k] - keys[k - 1]));
      g.push_back(closed[k] ? 1.0 : 0.0);
    }
  }
  const auto T = static_cast<Eigen::Index>(p.size());
  const Eigen::Quaterniond q(X0.linear());
  const Eigen::Vector3d rotvec = cavla::rotation_vector_from_quaternion(q);
  cavla::Episode e;
  e.actions = cavla::RowMatrixXd::Zero(T, 7);
  e.gripper_states.resize(T, 2);
  e.ee_pos.resize(T, 3);
  e.ee_ori.resize(T, 3);
  e.waypoints.resize(T, 8);
  for (Eigen::Index t = 0; t < T; ++t) {
    const double w = g[static_cast<size_t>(t)] > 0.5 ? 0.05 : 0.08;
    e.gripper_states.row(t) << w / 2, -w / 2;
    e.ee_pos.row(t) = p[static_cast<size_t>(t)].transpose();
    e.ee_ori.row(t) = rotvec.transpose();
    const Eigen::Quaterniond qc = cavla::canonical(q);
    e.waypoints.row(t) << p[static_cast<size_t>(t)].transpose(), qc.w(), qc.x(), qc.y(), qc.z(),
        g[static_cast<size_t>(t)];
  }
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "pick_place_20hz.hdf5").string();
  cavla::EpisodeWriter writer(path, {});
  writer.write(e);
  writer.close();
  return path;
}

}  // namespace

TEST(Replay, ComparesIdenticalAndShiftedPaths) {
  std::vector<Eigen::Isometry3d> a(5, Eigen::Isometry3d::Identity()), b = a;
  for (int i = 0; i < 5; ++i) {
    a[static_cast<size_t>(i)].translation() = Eigen::Vector3d(0.1 * i, 0, 0);
    b[static_cast<size_t>(i)].translation() = Eigen::Vector3d(0.1 * i, 0.01, 0);
  }
  const std::vector<double> g = {0, 0, 1, 1, 0};
  const auto same = cavla::compare_paths(a, g, a, g, 1.0, 1.0);
  EXPECT_EQ(same.ade_m, 0.0);
  EXPECT_EQ(same.frechet_m, 0.0);
  EXPECT_EQ(same.gripper_accuracy, 1.0);
  const auto shifted = cavla::compare_paths(b, {0, 0, 1, 0, 0}, a, g, 1.2, 1.0);
  EXPECT_NEAR(shifted.ade_m, 0.01, 1e-12);
  EXPECT_NEAR(shifted.fde_m, 0.01, 1e-12);
  EXPECT_NEAR(shifted.frechet_m, 0.01, 1e-12);
  EXPECT_NEAR(shifted.dtw_m, 0.01, 1e-12);
  EXPECT_NEAR(shifted.gripper_accuracy, 0.8, 1e-12);
  EXPECT_NEAR(shifted.duration_ratio, 1.2, 1e-12);
}

TEST(Replay, GroundTruthWaypointsAt20HzReplayWithinFiveMillimetres) {
  const cavla::EpisodeReader reader(write_pick_place_episode());
  const cavla::Episode e = reader.read(0);
  const cavla::WaypointSmoother smoother(panda());
  const auto r = cavla::replay_waypoints(smoother, e.waypoints);
  EXPECT_EQ(r.refused, 0) << r.refusal;
  EXPECT_LE(r.metrics.ade_m, 0.005);
  EXPECT_LE(r.metrics.rot_max_deg, 1.0);
  EXPECT_EQ(r.metrics.gripper_accuracy, 1.0);
  EXPECT_NEAR(r.metrics.duration_ratio, 1.0, 0.01);
  const auto v = cavla::validate_trajectory(r.executed, panda().limits());
  EXPECT_TRUE(v.valid) << v.message();
  // The executed trajectory is one continuous 1 kHz stream.
  for (size_t i = 1; i < r.executed.samples.size(); ++i) {
    ASSERT_NEAR(r.executed.samples[i].t_s - r.executed.samples[i - 1].t_s, 0.001, 1e-9) << i;
  }
}

TEST(Replay, RefusesTooFewWaypoints) {
  const cavla::WaypointSmoother smoother(panda());
  EXPECT_THROW(cavla::replay_waypoints(smoother, cavla::RowMatrixXd::Zero(1, 8)), cavla::WaypointsError);
}
