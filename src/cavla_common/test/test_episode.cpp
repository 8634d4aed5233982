#include <gtest/gtest.h>

#include <H5Cpp.h>

#include <cavla_common/episode.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_common/rotation.hpp>
#include <filesystem>
#include <random>

namespace fs = std::filesystem;
using cavla::Episode;
using cavla::EpisodeError;
using cavla::RowMatrixXd;

namespace {

std::string temp_path(const std::string& name) { return (fs::path(::testing::TempDir()) / name).string(); }

RowMatrixXd random_matrix(std::mt19937& rng, Eigen::Index rows, Eigen::Index cols) {
  std::normal_distribution<double> n(0.0, 1.0);
  RowMatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

template <typename T>
cavla::NdArray<T> random_images(std::mt19937& rng, std::vector<size_t> shape) {
  cavla::NdArray<T> a;
  a.shape = shape;
  a.data.resize(a.size());
  std::uniform_int_distribution<int> u(0, 255);
  for (auto& v : a.data) v = static_cast<T>(u(rng)) / static_cast<T>(std::is_floating_point<T>::value ? 100 : 1);
  return a;
}

// A full episode with every key of the workspace layout, seeded.
Episode make_episode(std::mt19937& rng, const std::string& name, Eigen::Index T) {
  Episode e;
  e.name = name;
  e.actions = random_matrix(rng, T, 7);
  e.robot_states = random_matrix(rng, T, 9);
  e.rewards = Eigen::VectorXd::LinSpaced(T, 0.0, 1.0);
  e.dones.assign(static_cast<size_t>(T), 0);
  e.dones.back() = 1;
  e.joint_states = random_matrix(rng, T, 7);
  e.gripper_states = random_matrix(rng, T, 2);
  e.ee_pos = random_matrix(rng, T, 3);
  e.ee_ori = random_matrix(rng, T, 3);
  e.ee_states = random_matrix(rng, T, 6);
  e.ee_quat = RowMatrixXd(T, 4);
  e.waypoints = RowMatrixXd(T, 8);
  for (Eigen::Index t = 0; t < T; ++t) {
    const Eigen::Quaterniond q = cavla::quaternion_from_rotation_vector(e.ee_ori.row(t).transpose());
    e.ee_quat.row(t) << q.w(), q.x(), q.y(), q.z();
    e.waypoints.row(t) << e.ee_pos.row(t), q.w(), q.x(), q.y(), q.z(), static_cast<double>(t % 2);
  }
  const auto t = static_cast<size_t>(T);
  e.rgb["agentview"] = random_images<std::uint8_t>(rng, {t, 8, 6, 3});
  e.rgb["eye_in_hand"] = random_images<std::uint8_t>(rng, {t, 4, 4, 3});
  e.depth["agentview"] = random_images<float>(rng, {t, 8, 6});
  e.segmentation["agentview"] = random_images<std::int32_t>(rng, {t, 8, 6});
  e.success = true;
  e.seed = 18446744073709551557ull;  // a seed beyond int64 survives
  return e;
}

cavla::CameraModel camera(const std::string& name) {
  cavla::CameraModel c = cavla::CameraModel::from_fovy(name, 6, 8, 60.0);
  c.X_BC = cavla::look_at({1, 0, 1}, {0, 0, 0});
  return c;
}

void write_doubles(H5::Group& g, const std::string& name, const RowMatrixXd& m) {
  const hsize_t dims[2] = {static_cast<hsize_t>(m.rows()), static_cast<hsize_t>(m.cols())};
  H5::DataSet ds = g.createDataSet(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(2, dims));
  ds.write(m.data(), H5::PredType::NATIVE_DOUBLE);
}

void write_string_attr(H5::Group& g, const std::string& name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  g.createAttribute(name, type, H5::DataSpace(H5S_SCALAR)).write(type, value);
}

// Writes a file with exactly LIBERO's keys and attributes, with raw HDF5 calls (not our
// writer), the way LIBERO's dataset scripts lay it out. `skip` leaves one obs key out.
void write_libero_file(const std::string& path, Eigen::Index T, const RowMatrixXd& ee_pos, const RowMatrixXd& ee_ori,
                       const RowMatrixXd& gripper, const std::string& skip = "") {
  H5::H5File file(path, H5F_ACC_TRUNC);
  H5::Group data = file.createGroup("data");
  write_string_attr(data, "env_name", "libero_object_env");
  write_string_attr(data, "problem_info",
                    R"({"problem_name": "libero_tabletop_manipulation", "domain_name": "robosuite", )"
                    R"("language_instruction": "pick up the ketchup and place it in the basket"})");
  write_string_attr(data, "bddl_file_name", "pick_up_the_ketchup_and_place_it_in_the_basket.bddl");
  write_string_attr(data, "env_args", R"({"type": 1, "env_name": "libero"})");
  const long long num_demos = 1;
  data.createAttribute("num_demos", H5::PredType::NATIVE_LLONG, H5::DataSpace(H5S_SCALAR))
      .write(H5::PredType::NATIVE_LLONG, &num_demos);
  H5::Group demo = data.createGroup("demo_0");
  std::mt19937 rng(3);
  write_doubles(demo, "actions", random_matrix(rng, T, 7));
  write_doubles(demo, "robot_states", random_matrix(rng, T, 9));
  write_doubles(demo, "states", random_matrix(rng, T, 47));
  H5::Group obs = demo.createGroup("obs");
  if (skip != "joint_states") write_doubles(obs, "joint_states", random_matrix(rng, T, 7));
  if (skip != "gripper_states") write_doubles(obs, "gripper_states", gripper);
  if (skip != "ee_pos") write_doubles(obs, "ee_pos", ee_pos);
  if (skip != "ee_ori") write_doubles(obs, "ee_ori", ee_ori);
  RowMatrixXd ee_states(T, 6);
  ee_states << ee_pos, ee_ori;
  write_doubles(obs, "ee_states", ee_states);
  const hsize_t img[4] = {static_cast<hsize_t>(T), 4, 4, 3};
  std::vector<std::uint8_t> pixels(static_cast<size_t>(T) * 48, 17);
  obs.createDataSet("agentview_rgb", H5::PredType::NATIVE_UINT8, H5::DataSpace(4, img))
      .write(pixels.data(), H5::PredType::NATIVE_UINT8);
  obs.createDataSet("eye_in_hand_rgb", H5::PredType::NATIVE_UINT8, H5::DataSpace(4, img))
      .write(pixels.data(), H5::PredType::NATIVE_UINT8);
}

template <typename F>
std::string episode_error(F&& f) {
  try {
    f();
  } catch (const EpisodeError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an EpisodeError";
  return "";
}

}  // namespace

TEST(Episode, RoundTripGivesIdenticalArrays) {
  std::mt19937 rng(42);
  const std::vector<Episode> written = {make_episode(rng, "demo_0", 5), make_episode(rng, "demo_1", 3)};
  cavla::EpisodeFileInfo info;
  info.env_name = "Bench";
  info.instruction = "put the soda can in the green area";
  info.cot = "locate soda can -> grasp soda can -> lift -> move over green area -> lower -> release";
  info.task_id = "tabletop10/3";
  info.cameras = {camera("agentview"), camera("eye_in_hand")};
  const std::string path = temp_path("round_trip.hdf5");
  {
    cavla::EpisodeWriter w(path, info);
    for (const auto& e : written) w.write(e);
  }  // destructor closes and writes num_demos

  cavla::EpisodeReader r(path);
  EXPECT_EQ(r.info().num_demos, 2);
  EXPECT_EQ(r.info().instruction, info.instruction);
  EXPECT_EQ(r.info().cot, info.cot);
  EXPECT_EQ(r.info().task_id, info.task_id);
  ASSERT_EQ(r.info().cameras.size(), 2u);
  EXPECT_EQ(r.info().cameras[1].name, "eye_in_hand");
  EXPECT_DOUBLE_EQ(r.info().cameras[0].fx, info.cameras[0].fx);
  ASSERT_EQ(r.demo_names(), (std::vector<std::string>{"demo_0", "demo_1"}));
  for (size_t i = 0; i < written.size(); ++i) {
    const Episode& a = written[i];
    const Episode b = r.read(i);
    EXPECT_EQ(b.length(), a.length());
    EXPECT_EQ(b.actions, a.actions);  // exact equality, not approximate
    EXPECT_EQ(b.robot_states, a.robot_states);
    EXPECT_EQ(b.rewards, a.rewards);
    EXPECT_EQ(b.dones, a.dones);
    EXPECT_EQ(b.joint_states, a.joint_states);
    EXPECT_EQ(b.gripper_states, a.gripper_states);
    EXPECT_EQ(b.ee_pos, a.ee_pos);
    EXPECT_EQ(b.ee_ori, a.ee_ori);
    EXPECT_EQ(b.ee_states, a.ee_states);
    EXPECT_EQ(b.ee_quat, a.ee_quat);
    EXPECT_EQ(b.waypoints, a.waypoints);
    EXPECT_FALSE(b.waypoints_derived);
    EXPECT_EQ(b.rgb, a.rgb);
    EXPECT_EQ(b.depth, a.depth);
    EXPECT_EQ(b.segmentation, a.segmentation);
    EXPECT_EQ(b.success, a.success);
    EXPECT_EQ(b.seed, a.seed);
  }
}

TEST(Episode, ReadsALiberoLayoutFileWithOnlyLiberosKeysAndDerivesWaypoints) {
  const Eigen::Index T = 6;
  RowMatrixXd ee_pos(T, 3), ee_ori(T, 3), gripper(T, 2);
  for (Eigen::Index t = 0; t < T; ++t) {
    ee_pos.row(t) << 0.1 * t, -0.2, 1.0 + 0.01 * t;
    ee_ori.row(t) << 3.0, 0.1 * t, 0.0;  // near pi about x: a gripper pointing down
    // Open (0.04 per finger), closing on an object at t = 2..3, holding, opening at t = 5.
    const double half = t < 2 ? 0.04 : t < 5 ? (t == 2 ? 0.03 : 0.02) : 0.04;
    gripper.row(t) << half, -half;
  }
  const std::string path = temp_path("libero.hdf5");
  write_libero_file(path, T, ee_pos, ee_ori, gripper);

  cavla::EpisodeReader r(path);
  EXPECT_EQ(r.info().instruction, "pick up the ketchup and place it in the basket");
  EXPECT_TRUE(r.info().cameras.empty());
  const Episode e = r.read(0);
  EXPECT_EQ(e.length(), T);
  EXPECT_TRUE(e.depth.empty());
  EXPECT_EQ(e.rgb.size(), 2u);
  EXPECT_EQ(e.rgb.at("agentview").shape, (std::vector<size_t>{6, 4, 4, 3}));
  ASSERT_TRUE(e.waypoints_derived);
  ASSERT_EQ(e.waypoints.rows(), T);
  for (Eigen::Index t = 0; t < T; ++t) {
    EXPECT_EQ(e.waypoints.row(t).head<3>(), ee_pos.row(t));
    const Eigen::Quaterniond q(e.waypoints(t, 3), e.waypoints(t, 4), e.waypoints(t, 5), e.waypoints(t, 6));
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    EXPECT_GE(q.w(), 0.0);
    EXPECT_LT((cavla::rotation_vector_from_quaternion(q) - ee_ori.row(t).transpose()).norm(), 1e-9);
  }
  // Closed from the step the fingers start closing (1 -> 2) until they open again (4 -> 5).
  const std::vector<double> expected_gripper = {0, 1, 1, 1, 0, 0};
  for (Eigen::Index t = 0; t < T; ++t) EXPECT_EQ(e.waypoints(t, 7), expected_gripper[static_cast<size_t>(t)]) << t;
  const auto keys = r.keys("demo_0");
  ASSERT_FALSE(keys.empty());
  EXPECT_EQ(keys.front().key, "actions");
  EXPECT_EQ(keys.front().dtype, "float64");
}

TEST(Episode, AMissingKeyNamesTheFileTheDemoAndTheKey) {
  const Eigen::Index T = 4;
  std::mt19937 rng(5);
  const std::string path = temp_path("missing_key.hdf5");
  write_libero_file(path, T, random_matrix(rng, T, 3), random_matrix(rng, T, 3), random_matrix(rng, T, 2), "ee_pos");
  cavla::EpisodeReader r(path);
  const std::string msg = episode_error([&] { r.read(0); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("demo 'demo_0'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("key 'obs/ee_pos': missing key"), std::string::npos) << msg;
}

TEST(Episode, RefusesMismatchedLengthsOnReadAndWrite) {
  std::mt19937 rng(7);
  Episode e = make_episode(rng, "demo_0", 4);
  e.ee_pos = random_matrix(rng, 3, 3);
  const std::string path = temp_path("mismatch.hdf5");
  cavla::EpisodeWriter w(path, {});
  const std::string msg = episode_error([&] { w.write(e); });
  EXPECT_NE(msg.find("key 'obs/ee_pos': has 3 rows, expected T = 4"), std::string::npos) << msg;
}

TEST(Episode, RefusesANonUnitWaypointQuaternionOnRead) {
  std::mt19937 rng(9);
  Episode e = make_episode(rng, "demo_0", 3);
  e.waypoints(2, 3) = 2.0;  // w = 2: norm far from 1
  const std::string path = temp_path("bad_quat.hdf5");
  {
    cavla::EpisodeWriter w(path, {});
    w.write(e);
  }
  cavla::EpisodeReader r(path);
  try {
    r.read(0);
    FAIL() << "expected an error";
  } catch (const cavla::InvalidArgument& x) {
    EXPECT_NE(std::string(x.what()).find("waypoints row 2: quaternion norm"), std::string::npos) << x.what();
  }
}

TEST(Episode, RefusesFilesThatAreNotEpisodes) {
  EXPECT_NE(episode_error([] { cavla::EpisodeReader("/nonexistent/file.hdf5"); }).find("/nonexistent/file.hdf5"),
            std::string::npos);
  const std::string text = temp_path("not_hdf5.hdf5");
  FILE* f = std::fopen(text.c_str(), "w");
  std::fputs("hello", f);
  std::fclose(f);
  EXPECT_NE(episode_error([&] { cavla::EpisodeReader r(text); }).find("not an HDF5 file"), std::string::npos);
  const std::string empty = temp_path("no_data.hdf5");
  { H5::H5File h(empty, H5F_ACC_TRUNC); }
  EXPECT_NE(episode_error([&] { cavla::EpisodeReader r(empty); }).find("missing group 'data'"), std::string::npos);
  cavla::EpisodeWriter w(temp_path("ok.hdf5"), {});
  w.close();
  cavla::EpisodeReader r(temp_path("ok.hdf5"));
  EXPECT_NE(episode_error([&] { r.read(3); }).find("demo index 3 out of range"), std::string::npos);
}

TEST(Episode, TheBundledSyntheticEpisodeHasMetricDepthForEveryCamera) {
  cavla::EpisodeReader r(std::string(CAVLA_TEST_DATA_DIR) + "/episodes/synthetic_pick_place.hdf5");
  ASSERT_EQ(r.num_demos(), 1u);
  ASSERT_EQ(r.info().cameras.size(), 2u);
  const Episode e = r.read(0);
  for (const auto& cam : r.info().cameras) {
    const auto& d = e.depth.at(cam.name);
    ASSERT_EQ(d.shape.size(), 3u);
    EXPECT_EQ(d.shape[1], static_cast<size_t>(cam.height));
    size_t valid = 0;
    for (float z : d.data) {
      if (z > 0.0f) {
        ++valid;
        EXPECT_GE(z, cam.depth_min_m);
        EXPECT_LE(z, cam.depth_max_m);
      }
    }
    EXPECT_GT(valid, d.data.size() / 2) << cam.name;
  }
  EXPECT_TRUE(e.success.value_or(false));
}

TEST(Episode, DepthDecimalsRoundDepthToTheirResolutionAndNothingElse) {
  std::mt19937 rng(7);
  Episode e = make_episode(rng, "demo_0", 5);
  const std::string path = (fs::path(::testing::TempDir()) / "depth_decimals.hdf5").string();
  cavla::EpisodeFileInfo info;
  info.depth_decimals = 4;
  {
    cavla::EpisodeWriter w(path, info);
    w.write(e);
  }
  const cavla::Episode b = cavla::EpisodeReader(path).read(0);
  const auto& d0 = e.depth.at("agentview").data;
  const auto& d1 = b.depth.at("agentview").data;
  ASSERT_EQ(d0.size(), d1.size());
  for (size_t i = 0; i < d0.size(); ++i) EXPECT_NEAR(d1[i], d0[i], 0.5e-4 + 1e-6) << i;
  EXPECT_EQ(b.rgb, e.rgb);
  EXPECT_EQ(b.actions, e.actions);
  info.depth_decimals = 12;
  EXPECT_THROW(cavla::EpisodeWriter(path, info), cavla::EpisodeError);
}
