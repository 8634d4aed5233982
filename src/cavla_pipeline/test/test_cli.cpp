// Runs the `cavla` executable as a user would and checks its output and exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include <cavla_common/testing/scratch_dir.hpp>

namespace fs = std::filesystem;

namespace {

struct CliRun {
  int exit_code = -1;
  std::string out;  // stdout only
  std::string err;  // stderr only
};

CliRun cavla_cli(const std::string& args) {
  const std::string err_file = (fs::path(::testing::TempDir()) / "cavla_stderr.txt").string();
  const std::string cmd = std::string(CAVLA_EXE) + " " + args + " 2>" + err_file;
  CliRun r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  FILE* e = std::fopen(err_file.c_str(), "r");
  while (e && (n = fread(buf.data(), 1, buf.size(), e)) > 0) r.err.append(buf.data(), n);
  if (e) std::fclose(e);
  return r;
}

// The verbs of the policy exist only where cavla_core (libtorch) was built.
#ifdef CAVLA_HAVE_CORE
#define REQUIRE_CORE() (void)0
#else
#define REQUIRE_CORE() GTEST_SKIP() << "this build has no cavla_core"
#endif

using ::cavla::testing::ScratchDir;

const std::string kData = CAVLA_TEST_DATA_DIR;
const std::string kKetchup = kData + "/tasks/libero_object/pick_up_the_ketchup_and_place_it_in_the_basket.bddl";
const std::string kEpisode = kData + "/episodes/synthetic_pick_place.hdf5";

}  // namespace

TEST(CavlaCli, TaskShowPrintsObjectsRegionsAndGoalsOfEveryLiberoTask) {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(kData + "/tasks/libero_object")) {
    if (entry.path().extension() != ".bddl") continue;
    ++files;
    const CliRun r = cavla_cli("task show " + entry.path().string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["objects"].size(), 7u);
    EXPECT_EQ(j["regions"].size(), 8u);
    ASSERT_EQ(j["goal_atoms"].size(), 1u);
    const std::string goal = j["goal_atoms"][0];
    EXPECT_EQ(goal.rfind("(In ", 0), 0u) << goal;
  }
  EXPECT_EQ(files, 10);
  const auto j = nlohmann::json::parse(cavla_cli("task show --compact " + kKetchup).out);
  EXPECT_EQ(j["language"], "Pick the ketchup and place it in the basket");
  EXPECT_EQ(j["objects"][0]["name"], "ketchup_1");
  EXPECT_EQ(j["objects"][0]["type"], "ketchup");
  EXPECT_EQ(j["regions"][0]["name"], "floor_bin_region");
  EXPECT_EQ(j["goal_text"], "(And (In ketchup_1 basket_1_contain_region))");
}

TEST(CavlaCli, TaskListSummarizesADirectory) {
  const CliRun r = cavla_cli("task list --json " + kData + "/tasks/libero_object");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.size(), 10u);
  EXPECT_EQ(j[0]["file"], "pick_up_the_alphabet_soup_and_place_it_in_the_basket.bddl");
}

TEST(CavlaCli, TaskShowReportsAMalformedFileWithLineAndColumn) {
  const std::string bad = (fs::path(::testing::TempDir()) / "bad.bddl").string();
  FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("(define (problem p)\n  (:objects a - box\n", f);
  std::fclose(f);
  const CliRun r = cavla_cli("task show " + bad);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cavla: error: " + bad + ":2:3: unbalanced '('"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST(CavlaCli, EpisodeInfoPrintsDemosLengthsKeysCamerasAndInstruction) {
  const CliRun r = cavla_cli("episode info " + kEpisode);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["instruction"], "put the red box on the green area");
  EXPECT_EQ(j["num_demos"], 1);
  ASSERT_EQ(j["cameras"].size(), 2u);
  EXPECT_EQ(j["cameras"][0]["name"], "agentview");
  ASSERT_EQ(j["demos"].size(), 1u);
  EXPECT_GT(j["demos"][0]["length"].get<int>(), 10);
  EXPECT_EQ(j["demos"][0]["waypoints"], "stored");
  bool has_depth = false;
  for (const auto& k : j["demos"][0]["keys"]) {
    if (k["key"] == "obs/agentview_depth") {
      has_depth = true;
      EXPECT_EQ(k["dtype"], "float32");
      EXPECT_EQ(k["shape"][0], j["demos"][0]["length"]);
    }
  }
  EXPECT_TRUE(has_depth);
}

TEST(CavlaCli, EpisodeFrameWritesAPictureAndDepthStatistics) {
  const std::string png = (fs::path(::testing::TempDir()) / "frame.png").string();
  fs::remove(png);
  const CliRun r = cavla_cli("episode frame " + kEpisode + " --step 20 --scale 2 --out " + png);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(png));
  EXPECT_GT(fs::file_size(png), 1000u);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GT(j["cameras"]["agentview"]["valid_fraction"].get<double>(), 0.5);
  EXPECT_GT(j["cameras"]["agentview"]["depth_min_m"].get<double>(), 0.1);
  const CliRun bad = cavla_cli("episode frame " + kEpisode + " --step 100000 --out " + png);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("--step 100000 is out of range"), std::string::npos) << bad.err;
}

TEST(CavlaCli, BadInputExitsNonZeroWithAMessage) {
  CliRun r = cavla_cli("episode info " + kKetchup);  // a BDDL file is not HDF5
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not an HDF5 file"), std::string::npos) << r.err;
  r = cavla_cli("task show /nonexistent.bddl");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("/nonexistent.bddl"), std::string::npos) << r.err;
  r = cavla_cli("no-such-verb");
  EXPECT_NE(r.exit_code, 0);
  r = cavla_cli("--log-level loud task list " + kData + "/tasks/libero_object");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("log level 'loud'"), std::string::npos) << r.err;
}

TEST(CavlaCli, EveryVerbHasHelp) {
  for (const std::string verb : {"", "task", "task show", "task list", "episode", "episode info", "episode frame",
                                 "waypoints", "waypoints smooth", "bench", "bench waypoints", "bench reach",
                                 "bench sim", "replay", "sim", "sim render", "sim generate", "sim eval"}) {
    const CliRun r = cavla_cli(verb + " --help");
    EXPECT_EQ(r.exit_code, 0) << verb;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << verb << ": " << r.out;
  }
#ifdef CAVLA_HAVE_CORE
  for (const std::string verb : {"train", "export", "run", "bench policy", "bench pipeline"}) {
    const CliRun r = cavla_cli(verb + " --help");
    EXPECT_EQ(r.exit_code, 0) << verb;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << verb << ": " << r.out;
  }
#endif
}

TEST(CavlaCli, WaypointsSmoothWritesAValidTrajectoryCsv) {
  const std::string in = (fs::path(::testing::TempDir()) / "waypoints.csv").string();
  const std::string out = (fs::path(::testing::TempDir()) / "trajectory.csv").string();
  // A pose the Panda reaches near its rest posture, moving 4 cm along x with a minimum-jerk profile.
  FILE* f = std::fopen(in.c_str(), "w");
  std::fputs("t,x,y,z,qw,qx,qy,qz,gripper\n", f);
  for (int k = 0; k <= 8; ++k) {
    const double s = k / 8.0, h = s * s * s * (10 - 15 * s + 6 * s * s);
    std::fprintf(f, "%g,%g,0.0,0.45,0.0,1.0,0.0,0.0,%d\n", 0.05 * k + 0.05, 0.45 + 0.04 * h, k >= 6 ? 1 : 0);
  }
  std::fclose(f);
  const CliRun r = cavla_cli("waypoints smooth --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --in " +
                             in + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "solved");
  EXPECT_EQ(j["validation"], "valid");
  EXPECT_LE(j["tracking_error_mm"].get<double>(), 2.0);
  FILE* t = std::fopen(out.c_str(), "r");
  ASSERT_NE(t, nullptr);
  char header[512];
  ASSERT_NE(std::fgets(header, sizeof header, t), nullptr);
  EXPECT_EQ(std::string(header).rfind("t,q1,q2,q3,q4,q5,q6,q7,dq1", 0), 0u) << header;
  EXPECT_NE(std::string(header).find("ddq7,x,y,z,qw,qx,qy,qz,gripper"), std::string::npos) << header;
  int lines = 0;
  while (std::fgets(header, sizeof header, t)) ++lines;
  std::fclose(t);
  EXPECT_EQ(lines, j["samples"].get<int>());
}

TEST(CavlaCli, WaypointsSmoothRefusesAMalformedCsvNamingTheLine) {
  const std::string in = (fs::path(::testing::TempDir()) / "bad_waypoints.csv").string();
  FILE* f = std::fopen(in.c_str(), "w");
  std::fputs("t,x,y,z,qw,qx,qy,qz,gripper\n0.05,0.45,0,0.45,0,1,0,0,0\n0.10,0.46,0,0.45,0,1,0\n", f);
  std::fclose(f);
  const CliRun r = cavla_cli("waypoints smooth --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --in " +
                             in + " --out /dev/null");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(in + ":3:1: expected 9 columns"), std::string::npos) << r.err;
}

TEST(CavlaCli, ReplayWritesMetricsPlotsAndAReport) {
  const std::string dir = (fs::path(::testing::TempDir()) / "replay").string();
  fs::remove_all(dir);
  const CliRun r = cavla_cli("replay --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --episode " +
                             kEpisode + " --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key :
       {"ade_m", "fde_m", "rot_mean_deg", "rot_max_deg", "dtw_m", "frechet_m", "gripper_accuracy", "duration_ratio"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_LE(j["ade_m"].get<double>(), 0.005);
  EXPECT_EQ(j["executed_valid"], true);
  for (const char* file : {"metrics.json", "positions.png", "paths.png", "joints.png", "gripper.png", "report.md"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + file)) << file;
  }
}

TEST(CavlaCli, SimRenderWritesRgbMetricDepthAndSegmentation) {
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_render").string();
  fs::remove_all(dir);
  const CliRun r =
      cavla_cli("sim render --bddl " + kKetchup + " --cameras " + std::string(CAVLA_CONFIG_DIR) +
                "/cameras/tabletop.yaml --catalog " + std::string(CAVLA_CONFIG_DIR) + "/sim/objects.yaml --robot " +
                std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --size 64 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["backend"].get<std::string>().rfind("egl-", 0), 0u);
  EXPECT_EQ(j["objects"].size(), 7u);
  ASSERT_EQ(j["cameras"].size(), 2u);
  EXPECT_GT(j["cameras"][0]["depth_min_m"].get<double>(), 0.5);  // agentview stands across the table
  for (const char* file : {"agentview_rgb.png", "agentview_depth.png", "agentview_segmentation.png",
                           "agentview_depth_m.tiff", "eye_in_hand_rgb.png", "scene.xml", "render.json"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + file)) << file;
  }
  const CliRun bad =
      cavla_cli("sim render --bddl " + kKetchup + " --cameras " + std::string(CAVLA_CONFIG_DIR) +
                "/cameras/tabletop.yaml --catalog " + std::string(CAVLA_CONFIG_DIR) + "/sim/objects.yaml --robot " +
                std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --camera overhead --out " + dir);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("unknown camera 'overhead'"), std::string::npos) << bad.err;
}

namespace {
const std::string kTabletop10 = std::string(CAVLA_CONFIG_DIR) + "/suites/tabletop10.yaml";
}  // namespace

TEST(CavlaCli, SimEvalWritesResultsInTheDesignBriefsShape) {
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_eval").string();
  fs::remove_all(dir);
  const CliRun r = cavla_cli("sim eval --policy expert --suite " + kTabletop10 +
                             " --split seen --tasks pick_soda_can_green --trials 2 --seed 3 --record 1 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // --record 1: the first episode as a demo that `episode info` reads.
  const std::string rollouts = dir + "/rollouts/pick_soda_can_green.hdf5";
  const CliRun info = cavla_cli("episode info " + rollouts);
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["num_demos"], 1);
  std::ifstream in(dir + "/results.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["suite"], "tabletop10");
  EXPECT_EQ(j["policy"], "expert");
  EXPECT_EQ(j["seed"], 3);
  const auto& seen = j["splits"]["seen"];
  EXPECT_EQ(seen["trials"], 2);
  EXPECT_EQ(seen["successes"], 2);
  EXPECT_DOUBLE_EQ(seen["rate"].get<double>(), 1.0);
  ASSERT_EQ(seen["ci95"].size(), 2u);
  ASSERT_EQ(j["tasks"].size(), 1u);
  for (const char* key : {"task", "split", "trials", "successes", "rate", "ci95", "mean_steps"}) {
    EXPECT_TRUE(j["tasks"][0].contains(key)) << key;
  }
  EXPECT_TRUE(fs::exists(dir + "/results.md"));
  EXPECT_EQ(j["recordings"][0], rollouts);
  EXPECT_NE(r.out.find("| pick_soda_can_green | 2 | 2 | 100.0 |"), std::string::npos) << r.out;
}

TEST(CavlaCli, SimEvalRefusesUnknownPoliciesSplitsAndTasks) {
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_eval_bad").string();
  CliRun r = cavla_cli("sim eval --policy ckpt/none --suite " + kTabletop10 + " --out " + dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown policy 'ckpt/none'"), std::string::npos) << r.err;
  r = cavla_cli("sim eval --suite " + kTabletop10 + " --split unseen --split-index 7 --out " + dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("splits 0..4, not 7"), std::string::npos) << r.err;
  r = cavla_cli("sim eval --suite " + kTabletop10 + " --tasks pick_banana_green --out " + dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no task 'pick_banana_green'"), std::string::npos) << r.err;
}

TEST(CavlaCli, SimEvalRefusesAnUnknownExecutionAndOpenLoopForTheExpert) {
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_eval_execution").string();
  CliRun r = cavla_cli("sim eval --suite " + kTabletop10 + " --execution sideways --out " + dir);
  EXPECT_GE(r.exit_code, 100) << r.err;  // CLI11's usage error
  EXPECT_NE(r.err.find("--execution"), std::string::npos) << r.err;
  r = cavla_cli("sim eval --suite " + kTabletop10 + " --execution open_loop --tasks pick_soda_can_green --out " + dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--execution open_loop needs a checkpoint"), std::string::npos) << r.err;
}

TEST(CavlaCli, SimGenerateWritesLiberoLayoutDemosThatReplayRuns) {
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_generate").string();
  fs::remove_all(dir);
  CliRun r = cavla_cli("sim generate --suite " + kTabletop10 +
                       " --tasks pick_can_of_peas_green --episodes-per-task 1 --seed 4 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["tasks"][0]["kept"], 1);
  const std::string file = dir + "/pick_can_of_peas_green.hdf5";
  r = cavla_cli("episode info " + file);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"obs/agentview_rgb", "obs/eye_in_hand_depth", "obs/agentview_seg", "waypoints", "actions",
                          "Pick up the can of peas and place it in the green area"}) {
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  }
  r = cavla_cli("replay --episode " + file + " --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --out " +
                dir + "/replay");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir + "/replay/metrics.json");
  EXPECT_LT(nlohmann::json::parse(in)["ade_m"].get<double>(), 0.01);
}

TEST(CavlaCli, ReplayRunsOnTheBundledBenchEpisodes) {
  for (const char* name : {"pick_soda_can_green", "ketchup"}) {
    const std::string dir = (fs::path(::testing::TempDir()) / (std::string("replay_") + name)).string();
    const CliRun r = cavla_cli("replay --episode " + kData + "/episodes/bench/" + name + ".hdf5 --robot " +
                               std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --out " + dir);
    ASSERT_EQ(r.exit_code, 0) << name << ": " << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_LT(j["ade_m"].get<double>(), 0.005) << name;
    EXPECT_EQ(j["executed_valid"], true) << name;
    EXPECT_DOUBLE_EQ(j["gripper_accuracy"].get<double>(), 1.0) << name;
  }
}

TEST(CavlaCli, DepthCloudWritesTheSampledCloudAndAPicture) {
  const std::string dir = (fs::path(::testing::TempDir()) / "depth_cloud").string();
  fs::remove_all(dir);
  const std::string episode = kData + "/episodes/bench/pick_soda_can_green.hdf5";
  const std::string config = std::string(CAVLA_CONFIG_DIR) + "/depth/default.yaml";
  CliRun r = cavla_cli("depth cloud --episode " + episode + " --step 40 --camera eye_in_hand --config " + config +
                       " --out " + dir + "/wrist.ply");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["pixels"], 128 * 128);
  EXPECT_EQ(j["points_written"], 1024);
  EXPECT_TRUE(fs::exists(dir + "/wrist.ply"));
  EXPECT_TRUE(fs::exists(dir + "/wrist.png"));
  r = cavla_cli("depth cloud --episode " + episode + " --raw --config " + config + " --out " + dir + "/raw.pcd");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["points_written"], j["valid"]);
  r = cavla_cli("depth cloud --episode " + episode + " --camera overhead --config " + config + " --out " + dir +
                "/x.pcd");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown camera 'overhead' (the file has: agentview, eye_in_hand)"), std::string::npos) << r.err;
}

TEST(CavlaCli, SimServeFollowsATrajectoryFromSendTrajectoryAndEchoShowsTheJointStates) {
  const std::string config_dir = CAVLA_CONFIG_DIR;
  const int domain = 30 + static_cast<int>(::getpid() % 150);
  const ScratchDir scratch("cavla_serve");
  const fs::path& dir = scratch.path;
  const std::string config = (dir / "serve.yaml").string();
  std::ofstream(config) << "suite: " << config_dir << "/suites/tabletop10.yaml\n"
                        << "task: pick_soda_can_green\nseed: 0\n"
                        << "dds: {domain: " << domain << ", transport: profile, profiles: " << config_dir
                        << "/dds/profiles.xml}\n"
                        << "controller: {deadline_s: 0.0, start_tolerance_rad: 0.1}\n"
                        << "rates: {joint_states_hz: 100, cameras_hz: 0}\n";
  const std::string dds = " --domain " + std::to_string(domain) + " --profiles " + config_dir + "/dds/profiles.xml";
  FILE* serve =
      popen((std::string(CAVLA_EXE) + " sim serve --config " + config + " --seconds 10 2>/dev/null").c_str(), "r");
  ASSERT_NE(serve, nullptr);

  const CliRun echo = cavla_cli("bridge echo --topic /joint_states --count 1 --discovery-timeout 20" + dds);
  ASSERT_EQ(echo.exit_code, 0) << echo.err;
  const auto state = nlohmann::json::parse(echo.out);
  EXPECT_EQ(state["type"], "sensor_msgs::msg::dds_::JointState_");
  // The arm's 7 joints, then the two fingers (as franka_ros2 publishes them).
  std::vector<double> q = state["message"]["position"];
  ASSERT_EQ(q.size(), 9u);
  EXPECT_EQ(state["message"]["name"][7], "panda_finger_joint1");
  q.resize(7);

  // A 1 s minimum-jerk move of joint 1 by 0.2 rad from where the arm is, in the CSV of
  // `cavla waypoints smooth`.
  const std::string csv = (dir / "move.csv").string();
  {
    std::ofstream out(csv);
    out << "t,q1,q2,q3,q4,q5,q6,q7,dq1,dq2,dq3,dq4,dq5,dq6,dq7,ddq1,ddq2,ddq3,ddq4,ddq5,ddq6,ddq7,x,y,z,qw,qx,qy,qz,"
           "gripper\n";
    out.precision(12);
    for (int k = 0; k <= 1000; ++k) {
      const double s = 0.001 * k, b = s * s * s * (10 - 15 * s + 6 * s * s), db = 30 * s * s * (1 - 2 * s + s * s),
                   ddb = 60 * s * (1 - 3 * s + 2 * s * s);
      out << s;
      for (int j = 0; j < 7; ++j) out << "," << q[static_cast<std::size_t>(j)] + (j == 0 ? 0.2 * b : 0.0);
      for (int j = 0; j < 7; ++j) out << "," << (j == 0 ? 0.2 * db : 0.0);
      for (int j = 0; j < 7; ++j) out << "," << (j == 0 ? 0.2 * ddb : 0.0);
      out << ",0.5,0,0.3,1,0,0,0,0\n";
    }
  }
  const CliRun send =
      cavla_cli("bridge send-trajectory --in " + csv + " --robot " + config_dir + "/robots/panda.yaml" + dds);
  ASSERT_EQ(send.exit_code, 0) << send.err;
  EXPECT_EQ(nlohmann::json::parse(send.out)["points"], 101);

  std::string out;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), serve)) > 0) out.append(buf.data(), n);
  ASSERT_EQ(pclose(serve), 0);
  const auto summary = nlohmann::json::parse(out);
  EXPECT_EQ(summary["accepted"], 1);
  EXPECT_EQ(summary["refused"], 0);
  EXPECT_NEAR(summary["final_q"][0].get<double>(), q[0] + 0.2, 0.005);  // tracked, then held
  EXPECT_NEAR(summary["final_q"][1].get<double>(), q[1], 0.005);
}

TEST(CavlaCli, BridgeVerbsSayWhatIsMissing) {
  const CliRun echo =
      cavla_cli("bridge echo --topic /nobody_publishes_this --domain 231 --discovery-timeout 0.5 --profiles " +
                std::string(CAVLA_CONFIG_DIR) + "/dds/profiles.xml");
  EXPECT_EQ(echo.exit_code, 1);
  EXPECT_NE(echo.err.find("no writer of 'rt/nobody_publishes_this'"), std::string::npos) << echo.err;
  const CliRun send =
      cavla_cli("bridge send-trajectory --in " + kEpisode + " --profiles " + std::string(CAVLA_CONFIG_DIR) +
                "/dds/profiles.xml --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml");
  EXPECT_EQ(send.exit_code, 1);  // an HDF5 file is not a trajectory CSV
}

TEST(CavlaCli, RoiEntitiesReadsATaskOrAnInstruction) {
  const CliRun task =
      cavla_cli("roi entities --lexicon " + std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --bddl " + kKetchup);
  ASSERT_EQ(task.exit_code, 0) << task.err;
  const auto j = nlohmann::json::parse(task.out);
  EXPECT_EQ(j["objects"][0]["name"], "ketchup_1");
  EXPECT_EQ(j["locations"][0]["name"], "basket_1");
  const CliRun text = cavla_cli("roi entities --lexicon " + std::string(CAVLA_CONFIG_DIR) +
                                "/lexicon.yaml --instruction 'put the soda in the green area' --vocabulary "
                                "soda_can_1,green_area_1,sugar_box_1");
  ASSERT_EQ(text.exit_code, 0) << text.err;
  const auto k = nlohmann::json::parse(text.out);
  EXPECT_EQ(k["objects"][0]["name"], "soda_can_1");
  EXPECT_EQ(k["locations"][0]["name"], "green_area_1");
  EXPECT_NE(cavla_cli("roi entities --lexicon " + std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml").exit_code, 0);
}

TEST(CavlaCli, RoiShowTracksTheTaskThroughAnEpisodeAndDrawsIt) {
  const std::string dir = (fs::path(::testing::TempDir()) / "roi_show").string();
  fs::remove_all(dir);
  const std::string episode = kData + "/episodes/bench/pick_soda_can_green.hdf5";
  const std::string configs = " --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --catalog " +
                              std::string(CAVLA_CONFIG_DIR) + "/sim/objects.yaml --lexicon " +
                              std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml";
  const CliRun r = cavla_cli("roi show --episode " + episode + " --pictures 2 --strip 3 --out " + dir + configs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir + "/strip.png"));
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/roi.json"));
  ASSERT_EQ(j["pictures"].size(), 2u);
  for (const auto& p : j["pictures"]) EXPECT_GT(fs::file_size(p.get<std::string>()), 1000u);
  EXPECT_EQ(j["tracked"], (std::vector<std::string>{"soda_can_1", "green_area_1"}));
  EXPECT_TRUE(j["gripper_from_kinematics"].get<bool>());
  EXPECT_GE(j["worst_iou_vs_segmentation"]["soda_can_1"].get<double>(), 0.7);
  EXPECT_EQ(j["steps"].size(), j["track_update_ms"]["n"].get<std::size_t>() + 1);
  EXPECT_EQ(j["steps"][0]["coverage"], "partial");
  // Against the scene rebuilt from the seed, until the gripper closes (then the can moves): the
  // can's top-face centre within half a centimetre of its axis while the hand leaves it in view.
  EXPECT_GT(j["scene_error_steps"].get<int>(), 50);
  EXPECT_LT(j["scene_error_steps"].get<std::size_t>(), j["steps"].size());
  EXPECT_LT(j["scene_axis_error_cm"]["soda_can_1"]["p50"].get<double>(), 0.5);
  EXPECT_LT(std::abs(j["scene_top_error_cm"]["soda_can_1"]["p50"].get<double>()), 0.2);
  EXPECT_LT(j["scene_axis_error_cm"]["green_area_1"]["p50"].get<double>(), 0.5);
  const CliRun bad = cavla_cli("roi show --episode " + episode + " --camera overhead --out " + dir + configs);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("unknown camera 'overhead' (the file has: agentview, eye_in_hand)"), std::string::npos)
      << bad.err;
}

TEST(CavlaCli, RoiShowWithHoldHiddenKeepsTheCanOnItsAxisWhileTheHandCoversIt) {
  const std::string episode = kData + "/episodes/bench/pick_soda_can_green.hdf5";
  const std::string configs = " --robot " + std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --catalog " +
                              std::string(CAVLA_CONFIG_DIR) + "/sim/objects.yaml --lexicon " +
                              std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --pictures 1 --strip 2";
  auto show = [&](const std::string& name, const std::string& flags) {
    const std::string dir = (fs::path(::testing::TempDir()) / name).string();
    fs::remove_all(dir);
    const CliRun r = cavla_cli("roi show --episode " + episode + " --out " + dir + configs + flags);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(std::ifstream(dir + "/roi.json"));
  };
  const auto seen = show("roi_show_seen", ""), held = show("roi_show_held", " --hold-hidden");
  // In the last steps before the grasp the hand covers the can's top from the static camera:
  // read from what is still seen, the top face slides off the axis.
  EXPECT_GT(seen["scene_axis_error_cm"]["soda_can_1"]["max"].get<double>(), 1.5) << seen["scene_axis_error_cm"];
  // Held at its last clear view, it stays within half a centimetre until the gripper closes.
  EXPECT_LT(held["scene_axis_error_cm"]["soda_can_1"]["max"].get<double>(), 0.5) << held["scene_axis_error_cm"];
  EXPECT_LT(std::abs(held["scene_top_error_cm"]["soda_can_1"]["max"].get<double>()), 0.3);
  // It is held only while something is in front: not in the first step, in the last before the close.
  const int close = held["scene_error_steps"];
  EXPECT_FALSE(held["steps"][0].contains("held"));
  ASSERT_TRUE(held["steps"][close - 1].contains("held")) << held["steps"][close - 1].dump();
  EXPECT_EQ(held["steps"][close - 1]["held"], (std::vector<std::string>{"soda_can_1"}));
  EXPECT_FALSE(seen["steps"][close - 1].contains("held"));
}

TEST(CavlaCli, TrainWritesACheckpointMetricsAndACurveThatBenchPolicyLoads) {
  REQUIRE_CORE();
  const std::string dir = (fs::path(::testing::TempDir()) / "train_cli").string();
  fs::remove_all(dir);
  const std::string episode = kData + "/episodes/bench/pick_soda_can_green.hdf5";
  const std::string common = " --depth-config " + std::string(CAVLA_CONFIG_DIR) + "/depth/default.yaml";
  const CliRun r =
      cavla_cli("train --config " + kData + "/configs/train_tiny.yaml --data " + episode + " --out " + dir +
                " --frame-stride 16 --ablate cot --shift-px 1 --suite " + std::string(CAVLA_CONFIG_DIR) +
                "/suites/tabletop10.yaml --lexicon " + std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml" + common);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["steps"], 20);
  EXPECT_EQ(j["ablate"], std::vector<std::string>{"cot"});
  EXPECT_EQ(j["shift_px"], 1);  // the override, recorded with the run
  for (const char* f :
       {"/checkpoint/model.json", "/checkpoint/weights.pt", "/metrics.csv", "/loss.png", "/train.json"}) {
    EXPECT_TRUE(fs::exists(dir + f)) << f;
  }
  const auto model = nlohmann::json::parse(std::ifstream(dir + "/checkpoint/model.json"));
  EXPECT_FALSE(model["model"]["use_cot"].get<bool>());
  const CliRun b = cavla_cli("bench policy --checkpoint " + dir + "/checkpoint --episode " + episode +
                             " --steps 3 --out " + dir + "/bench.json");
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const auto bj = nlohmann::json::parse(b.out);
  EXPECT_EQ(bj["bench"], "policy");
  EXPECT_EQ(bj["metrics"]["policy_step_ms"]["n"], 3);
  EXPECT_GT(bj["metrics"]["policy_params_count"]["value"].get<double>(), 1000.0);
  // The checkpoint drives the bench (closed loop: ROI tracking, the chunk, smoothing).
  const CliRun eval =
      cavla_cli("sim eval --policy " + dir + "/checkpoint --suite " + std::string(CAVLA_CONFIG_DIR) +
                "/suites/tabletop10.yaml --tasks pick_soda_can_green --trials 1 --max-steps 8 --lexicon " +
                std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --out " + dir + "/eval");
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const auto ej = nlohmann::json::parse(std::ifstream(dir + "/eval/results.json"));
  EXPECT_EQ(ej["tasks"][0]["trials"], 1);
  EXPECT_EQ(ej["tasks"][0]["mean_steps"], 8.0);  // an untrained policy does not succeed in 8 steps
  // Open-loop predictions along the recorded demo, through the replay metrics.
  const CliRun replay = cavla_cli("replay --policy " + dir + "/checkpoint --episode " + episode + " --robot " +
                                  std::string(CAVLA_CONFIG_DIR) + "/robots/panda.yaml --catalog " +
                                  std::string(CAVLA_CONFIG_DIR) + "/sim/objects.yaml --lexicon " +
                                  std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --out " + dir + "/replay");
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  const auto rj = nlohmann::json::parse(std::ifstream(dir + "/replay/metrics.json"));
  EXPECT_EQ(rj["source"], dir + "/checkpoint");
  EXPECT_GE(rj["ade_m"].get<double>(), 0.0);
  // Bad input: an unknown ablation, a missing checkpoint.
  const CliRun bad = cavla_cli("train --config " + kData + "/configs/train_tiny.yaml --data " + episode + " --out " +
                               dir + " --ablate wings");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("unknown 'wings'"), std::string::npos) << bad.err;
  const CliRun missing = cavla_cli("bench policy --checkpoint " + dir + "/nothing --episode " + episode);
  EXPECT_NE(missing.exit_code, 0);
}

namespace {

/// A child process whose stdout is read at the end and which can be killed.
struct Child {
  pid_t pid = -1;
  int out_fd = -1;
  static Child start(const std::string& args) {
    int fds[2];
    if (::pipe(fds) != 0) return {};
    Child c;
    c.pid = ::fork();
    if (c.pid == 0) {
      ::dup2(fds[1], 1);
      ::close(fds[0]);
      ::close(fds[1]);
      ::execl("/bin/sh", "sh", "-c", (std::string("exec ") + CAVLA_EXE + " " + args).c_str(), nullptr);
      ::_exit(127);
    }
    ::close(fds[1]);
    c.out_fd = fds[0];
    return c;
  }
  /// Waits for the exit; the stdout and the exit code (-signal when killed).
  std::pair<std::string, int> finish() {
    std::string out;
    std::array<char, 4096> buf{};
    ssize_t n;
    while ((n = ::read(out_fd, buf.data(), buf.size())) > 0) out.append(buf.data(), static_cast<std::size_t>(n));
    ::close(out_fd);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return {out, WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status)};
  }
};

/// A deploy config for `sim serve` and `run` on a domain of this test's own.
std::string deploy_config(const fs::path& dir, int domain, double cameras_hz, const std::string& checkpoint,
                          const std::string& task = "pick_soda_can_green", const std::string& execution = "ensembled",
                          double deadline_s = 0.1) {
  const std::string c = CAVLA_CONFIG_DIR;
  const std::string path = (dir / "deploy.yaml").string();
  std::ofstream(path) << "suite: " << c << "/suites/tabletop10.yaml\ntask: " << task << "\nseed: 0\n"
                      << "dds: {domain: " << domain << ", transport: profile, profiles: " << c << "/dds/profiles.xml}\n"
                      << "controller: {deadline_s: " << deadline_s << ", start_tolerance_rad: 0.1}\n"
                      << "rates: {joint_states_hz: 100, cameras_hz: " << cameras_hz << "}\n"
                      << "policy: {checkpoint: " << checkpoint << ", rate_hz: 10, threads: 1, startup_timeout_s: 1.5, "
                      << "execution: " << execution << ", "
                      << "lexicon: " << c << "/lexicon.yaml, log: " << (dir / "log.jsonl").string() << "}\n";
  return path;
}

std::vector<nlohmann::json> json_lines(const fs::path& file) {
  std::vector<nlohmann::json> out;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    auto j = nlohmann::json::parse(line, nullptr, false);  // the writer may be mid-line
    if (!j.is_discarded()) out.push_back(std::move(j));
  }
  return out;
}

const std::string kDefaultModel = kData + "/models/default";

/// The end of what a child wrote to its stderr file, for a failure message: the test keeps the
/// child's stderr out of its own output unless something went wrong.
std::string stderr_tail(const fs::path& file) {
  std::ifstream in(file);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  constexpr std::size_t kTail = 3000;
  return "\n--- " + file.string() + " (end) ---\n" + (text.size() > kTail ? text.substr(text.size() - kTail) : text);
}

}  // namespace

TEST(CavlaCli, RunClosesTheLoopWithSimServeOverDdsAndHoldsWhenTheControllerIsKilled) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_run");
  const fs::path& dir = scratch.path;
  const int domain = 30 + static_cast<int>((::getpid() + 7) % 150);
  const std::string config = deploy_config(dir, domain, 20, kDefaultModel);
  Child serve = Child::start("sim serve --config " + config + " --seconds 60 2>" + (dir / "serve.stderr").string());
  Child run = Child::start("run --config " + config + " --seconds 12 2>" + (dir / "run.stderr").string());
  // Kill the controller once the policy has sent trajectories for a while.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  for (;;) {
    const auto lines = json_lines(dir / "log.jsonl");
    const auto sent = std::count_if(lines.begin(), lines.end(),
                                    [](const nlohmann::json& l) { return l.value("status", "") == "sent"; });
    if (sent >= 5 || std::chrono::steady_clock::now() > until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  ::kill(serve.pid, SIGKILL);
  EXPECT_EQ(serve.finish().second, -SIGKILL);
  const auto [out, code] = run.finish();
  ASSERT_EQ(code, 0) << out << stderr_tail(dir / "run.stderr");
  const auto summary = nlohmann::json::parse(out);
  EXPECT_GE(summary["sent"].get<int>(), 5) << summary.dump(2);
  EXPECT_GT(summary["holds"].get<int>(), 0) << summary.dump(2);
  EXPECT_TRUE(summary["holds_by_reason"].contains("stale state")) << summary.dump(2);
  EXPECT_TRUE(summary["superseded_commands"].is_number_unsigned()) << summary.dump(2);  // writes to the dead controller
  EXPECT_GT(summary["latency"]["loop_step_ms"]["n"].get<int>(), 0);
  // The log ends in holds that name the silent topic.
  const auto lines = json_lines(dir / "log.jsonl");
  ASSERT_FALSE(lines.empty());
  // Each stall the summary counts is a log line, at 2 s or more of stillness.
  const auto stalled = std::count_if(lines.begin(), lines.end(), [](const nlohmann::json& l) {
    return l.value("stalled", false) && l.value("still_s", 0.0) >= 2.0 - 1e-6;
  });
  EXPECT_EQ(summary["stalls"].get<long>(), stalled) << summary.dump(2);
  // The entities are detected once, on the first frames, in a period of its own before any step.
  const auto is = [](const char* status) {
    return [status](const nlohmann::json& l) { return l.value("status", "") == status; };
  };
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(), is("detected")), 1);
  const auto detected = std::find_if(lines.begin(), lines.end(), is("detected"));
  EXPECT_LT(detected - lines.begin(), std::find_if(lines.begin(), lines.end(), is("sent")) - lines.begin());
  EXPECT_FALSE(detected->contains("ms")) << detected->dump();  // not a step: no stage times
  EXPECT_GT(summary["detect_ms"].get<double>(), 0.0) << summary.dump(2);
  EXPECT_NE(lines.back()["status"], "sent");
  EXPECT_NE(lines.back().value("reason", "").find("rt/joint_states"), std::string::npos) << lines.back().dump();
}

TEST(CavlaCli, RunInOpenLoopKeepsTheControllersWatchdogFedWhileAChunkRuns) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_run_open");
  const fs::path& dir = scratch.path;
  const int domain = 30 + static_cast<int>((::getpid() + 89) % 150);
  // A chunk spans 8 policy periods (0.8 s at 10 Hz), the watchdog 0.25 s: without the chunk
  // going out again every step, the controller would stop each chunk as stale.
  const std::string config = deploy_config(dir, domain, 20, kDefaultModel, "pick_soda_can_green", "open_loop", 0.25);
  // 10 s. The bench's contact physics went unstable in 4 of 18 such runs while trajectories
  // were sent unstamped (the controller replayed each one's first step backwards, thousands of
  // rad/s^2); stamped, 20 of 20 passed, so it runs 10 s again.
  Child serve = Child::start("sim serve --config " + config + " --seconds 13 2>" + (dir / "serve.stderr").string());
  Child run = Child::start("run --config " + config + " --seconds 10 2>" + (dir / "run.stderr").string());
  const auto [out, code] = run.finish();
  const auto [served, serve_code] = serve.finish();
  ASSERT_EQ(serve_code, 0) << served << stderr_tail(dir / "serve.stderr");
  ASSERT_EQ(code, 0) << out << stderr_tail(dir / "run.stderr");
  const auto summary = nlohmann::json::parse(out);
  EXPECT_GE(summary["sent"].get<int>(), 2) << summary.dump(2);
  const auto lines = json_lines(dir / "log.jsonl");
  EXPECT_GT(std::count_if(lines.begin(), lines.end(),
                          [](const nlohmann::json& l) { return l.value("status", "") == "executing"; }),
            5);
  const auto serve_summary = nlohmann::json::parse(served.substr(served.find('{')), nullptr, false);
  ASSERT_FALSE(serve_summary.is_discarded()) << served;
  for (const auto& e : serve_summary["events"]) EXPECT_NE(e["what"], "stale") << e.dump();
}

TEST(CavlaCli, RunHoldsAndNamesTheTopicOfACameraThatNeverPublishes) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_run_silent");
  const fs::path& dir = scratch.path;
  const int domain = 30 + static_cast<int>((::getpid() + 61) % 150);
  const std::string config = deploy_config(dir, domain, 0, kDefaultModel);  // the bench sends no images
  Child serve = Child::start("sim serve --config " + config + " --seconds 8 2>" + (dir / "serve.stderr").string());
  Child run = Child::start("run --config " + config + " --seconds 4 2>" + (dir / "run.stderr").string());
  const auto [out, code] = run.finish();
  serve.finish();
  ASSERT_EQ(code, 0) << out << stderr_tail(dir / "run.stderr");
  const auto summary = nlohmann::json::parse(out);
  EXPECT_EQ(summary["sent"], 0);
  EXPECT_TRUE(summary["holds_by_reason"].contains("no frames")) << summary.dump(2);
  const auto lines = json_lines(dir / "log.jsonl");
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.back().value("reason", "").find("rt/agentview/color/image_raw"), std::string::npos)
      << lines.back().dump();
}

TEST(CavlaCli, BenchPipelineTimesEveryStageAndHandsOffWarmFromTheSimulatedArm) {
  REQUIRE_CORE();
  const std::string dir = (fs::path(::testing::TempDir()) / "bench_pipeline_cli").string();
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cfg = CAVLA_CONFIG_DIR;
  const std::string common = "bench pipeline --checkpoint " + kDefaultModel + " --suite " + cfg +
                             "/suites/tabletop10.yaml --lexicon " + cfg + "/lexicon.yaml --profiles " + cfg +
                             "/dds/profiles.xml --episode " + kData + "/episodes/bench/pick_soda_can_green.hdf5" +
                             " --steps 20 --domain " + std::to_string(30 + static_cast<int>((::getpid() + 113) % 150));
  const CliRun sim = cavla_cli(common + " --robot sim --out " + dir + "/sim.json");
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  const auto s = nlohmann::json::parse(std::ifstream(dir + "/sim.json"));
  EXPECT_EQ(s["bench"], "pipeline");
  const auto& loop = s["metrics"]["loop_step_ms"];
  EXPECT_EQ(loop["n"], 20);
  EXPECT_EQ(loop["robot"], "sim");
  for (const char* stage : {"frames_in", "roi", "depth", "network", "reach", "smooth", "validate", "publish"}) {
    const auto& m = s["metrics"]["stage_" + std::string(stage) + "_ms"];
    ASSERT_TRUE(m.contains("p99")) << stage;
    EXPECT_LE(m["p50"].get<double>(), m["p99"].get<double>()) << stage;
  }
  // The arm follows what it is sent, so the steps after the first hand off from the running
  // trajectory; the recorded states never are where a plan says.
  EXPECT_EQ(loop["holds"], 0);
  EXPECT_EQ(loop["cold_starts"], 0);
  EXPECT_GT(loop["tcp_travel_m"].get<double>(), 0.02);
  const CliRun recorded = cavla_cli(common + " --robot recorded --out " + dir + "/recorded.json");
  ASSERT_EQ(recorded.exit_code, 0) << recorded.err;
  const auto r = nlohmann::json::parse(std::ifstream(dir + "/recorded.json"));
  EXPECT_GT(r["metrics"]["loop_step_ms"]["cold_starts"].get<int>(), 0);
  const CliRun bad = cavla_cli(common + " --robot mock --out " + dir + "/bad.json");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("--robot"), std::string::npos) << bad.err;
}

TEST(CavlaCli, RunRefusesAMissingCheckpointAndAnUnknownTask) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_run_bad");
  const fs::path& dir = scratch.path;
  const CliRun missing = cavla_cli("run --seconds 1 --config " + deploy_config(dir, 5, 0, (dir / "no_model").string()));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("no_model' does not exist"), std::string::npos) << missing.err;
  const CliRun unknown =
      cavla_cli("run --seconds 1 --config " + deploy_config(dir, 5, 0, kDefaultModel, "pick_the_moon"));
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.err.find("pick_the_moon"), std::string::npos) << unknown.err;
}

TEST(CavlaCli, RunRefusesANegativeThreadCountNamingTheKey) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_run_threads");
  const std::string path = deploy_config(scratch.path, 5, 0, kDefaultModel);
  std::ifstream in(path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  ASSERT_NE(text.find("threads: 1"), std::string::npos);
  text.replace(text.find("threads: 1"), 10, "threads: -2");
  std::ofstream(path) << text;
  const CliRun r = cavla_cli("run --seconds 1 --config " + path);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("threads"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("-2"), std::string::npos) << r.err;
}

TEST(CavlaCli, SimEvalOverDdsRunsEachEpisodeWithRunAsThePolicySideAndEndsInAHold) {
  REQUIRE_CORE();
  const ScratchDir scratch("cavla_eval_dds");
  const fs::path& dir = scratch.path;
  const int domain = 30 + static_cast<int>((::getpid() + 113) % 150);
  const std::string config = deploy_config(dir, domain, 20, kDefaultModel);
  const CliRun r = cavla_cli(
      "sim eval --policy " + kDefaultModel + " --transport dds --config " + config + " --suite " + kTabletop10 +
      " --tasks pick_soda_can_green --trials 1 --max-steps 20 --seed 5 --out " + (dir / "eval").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto results = nlohmann::json::parse(std::ifstream(dir / "eval/results.json"));
  EXPECT_EQ(results["splits"]["seen"]["trials"], 1);
  EXPECT_NE(results["policy"].get<std::string>().find("over DDS"), std::string::npos) << results["policy"];
  // The policy side ran as its own process, sent trajectories, and ended with a hold that the
  // bench's controller received.
  const auto summary = nlohmann::json::parse(std::ifstream(dir / "eval/dds/pick_soda_can_green_trial0.json"));
  EXPECT_GT(summary["sent"].get<int>(), 0) << summary.dump(2);
  EXPECT_EQ(summary["final"], "held_by_caller") << summary.dump(2);  // the hold reached a controller
  const auto lines = json_lines(dir / "eval/dds/pick_soda_can_green_trial0.jsonl");
  EXPECT_TRUE(
      std::any_of(lines.begin(), lines.end(), [](const nlohmann::json& l) { return l.value("status", "") == "sent"; }));
  // The expert has no DDS side.
  const CliRun expert =
      cavla_cli("sim eval --policy expert --transport dds --config " + config + " --suite " + kTabletop10 +
                " --tasks pick_soda_can_green --trials 1 --out " + (dir / "x").string());
  EXPECT_EQ(expert.exit_code, 1);
  EXPECT_NE(expert.err.find("--transport dds needs --policy CHECKPOINT"), std::string::npos) << expert.err;
}

TEST(CavlaCli, SimGenerateWithALeadPolicyRecordsTheExpertFromWhereTheCheckpointLeftTheArm) {
  REQUIRE_CORE();
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_generate_lead").string();
  fs::remove_all(dir);
  CliRun r =
      cavla_cli("sim generate --suite " + kTabletop10 + " --tasks pick_soda_can_green --episodes-per-task 1 --seed 4" +
                " --lead-policy " + kDefaultModel + " --lexicon " + std::string(CAVLA_CONFIG_DIR) +
                "/lexicon.yaml --handover 8,8 --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["lead_policy"], kDefaultModel);
  EXPECT_EQ(report["tasks"][0]["kept"], 1);
  EXPECT_EQ(report["tasks"][0]["handover_steps"], nlohmann::json::array({8}));
  EXPECT_EQ(report["tasks"][0]["lead_successes"], 0);
  const CliRun bad = cavla_cli("sim generate --suite " + kTabletop10 + " --tasks pick_soda_can_green --lead-policy " +
                               kDefaultModel + " --handover 9,3 --out " + dir + "/bad");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("--handover"), std::string::npos) << bad.err;
}

TEST(CavlaCli, SimEvalRunsACompoundOneMotionAtATimeAndStartsTheNextFromRestOnceTheFirstObjectLiesInItsPlace) {
  REQUIRE_CORE();
  // "Place both the sugar box and the mustard bottle in the orange area", with the sugar box
  // already in the orange area: the first motion is done from the start (the gripper open, the
  // tracked box inside the area), so the loop turns to the mustard bottle within a few steps,
  // after taking the arm back to its rest posture.
  const ScratchDir scratch("cavla_compound");
  const fs::path& dir = scratch.path;
  fs::create_directories(dir / "tasks");
  const std::string tasks = kData + "/tasks/tabletop10";
  std::ifstream in(tasks + "/both_sugar_box_mustard_bottle_orange.bddl");
  std::string bddl((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string init = "(On sugar_box_1 main_table_object_region)";
  ASSERT_NE(bddl.find(init), std::string::npos);
  bddl.replace(bddl.find(init), init.size(), "(On sugar_box_1 main_table_orange_area_region)");
  std::ofstream(dir / "tasks/first_placed.bddl") << bddl;
  const std::string c = CAVLA_CONFIG_DIR;
  std::ofstream(dir / "suite.yaml") << "name: first_placed\nrobot: " << c << "/robots/panda.yaml\ncameras: " << c
                                    << "/cameras/tabletop.yaml\ncatalog: " << c
                                    << "/sim/objects.yaml\ntasks_dir: " << (dir / "tasks").string()
                                    << "\nmax_steps: 120\ntasks:\n"
                                    << "  - {id: first_placed, bddl: first_placed.bddl, kind: compound}\n"
                                    << "splits:\n  - {name: s0, seen: [], unseen: [], similar: [first_placed]}\n";
  const CliRun r = cavla_cli("--log-level debug sim eval --policy " + kDefaultModel + " --lexicon " + c +
                             "/lexicon.yaml --suite " + (dir / "suite.yaml").string() +
                             " --split similar --trials 1 --seed 1 --out " + (dir / "eval").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Each motion reads as the narrative of that single pick-and-place, which the policy was trained on.
  EXPECT_NE(r.err.find("subtask 1 of 2: locate the sugar box -> grasp the sugar box -> lift the sugar box -> move "
                       "over the orange area -> lower the sugar box into the orange area -> release the sugar box"),
            std::string::npos)
      << r.err;
  const auto second = r.err.find("subtask 2 of 2: locate the mustard bottle");
  ASSERT_NE(second, std::string::npos) << r.err;
  // Then back to the rest posture, where the demos start, before the policy goes on. OMPL
  // plans on a worker thread while the steps hold; a later step sends the reach.
  const auto planning = r.err.find("between motions at t = ", second);
  ASSERT_NE(planning, std::string::npos) << r.err.substr(second);
  const auto launched = r.err.find(": planning a reach on the worker thread, holding", planning);
  ASSERT_NE(launched, std::string::npos) << r.err.substr(planning);
  const auto reached = std::min(r.err.find(": reach direct", launched), r.err.find(": reach planned", launched));
  ASSERT_NE(reached, std::string::npos) << r.err.substr(launched);
  // While the arm goes back, the policy does not run: its chunks (and their gripper) would be
  // blended into the chunks after the reach from states the arm has left. It takes over, with
  // nothing earlier to blend, for the reach's last period.
  const auto sent = r.err.find(": reach sent, ", reached);
  ASSERT_NE(sent, std::string::npos) << r.err.substr(reached);
  const auto takes_over = r.err.find("the policy takes over at t = ", sent);
  ASSERT_NE(takes_over, std::string::npos);
  const double t_takes_over = std::stod(r.err.substr(takes_over + std::strlen("the policy takes over at t = ")));
  const auto first_chunk = r.err.find("chunk at t = ", sent);
  ASSERT_NE(first_chunk, std::string::npos) << "the episode ended before the reach did: " << r.err.substr(sent);
  const double t_first_chunk = std::stod(r.err.substr(first_chunk + std::strlen("chunk at t = ")));
  EXPECT_GE(t_first_chunk, t_takes_over - 1e-6) << r.err.substr(sent, first_chunk - sent + 200);
  const std::string line = r.err.substr(first_chunk, r.err.find('\n', first_chunk) - first_chunk);
  EXPECT_NE(line.find("ensembled with 0 earlier"), std::string::npos) << line;
  // The sugar box, placed, is no entity of the second motion: the whole arm keeps clear of it
  // (its seen points, each with a column under it to the table).
  const auto aside = r.err.find("objects set aside: ", first_chunk);
  ASSERT_NE(aside, std::string::npos) << r.err.substr(first_chunk);
  EXPECT_GE(std::stoi(r.err.substr(aside + std::strlen("objects set aside: "))), 100)
      << r.err.substr(aside, r.err.find('\n', aside) - aside);
}

TEST(CavlaCli, SimEvalInOpenLoopRunsEachChunkToItsEndBeforeThePolicyPlansAgain) {
  REQUIRE_CORE();
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_eval_open_loop").string();
  fs::remove_all(dir);
  constexpr int kSteps = 30;
  const CliRun r = cavla_cli("--log-level debug sim eval --policy " + kDefaultModel + " --lexicon " +
                             std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --suite " + kTabletop10 +
                             " --tasks pick_soda_can_green --trials 1 --seed 5 --max-steps " + std::to_string(kSteps) +
                             " --execution open_loop --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto results = nlohmann::json::parse(std::ifstream(dir + "/results.json"));
  EXPECT_NE(results["policy"].get<std::string>().find("(open loop)"), std::string::npos) << results["policy"];
  // The policy's debug line "chunk at t = ..." is one per step it runs: a chunk spans 8 periods,
  // so open loop runs it about once in 7 steps, closed loop every step.
  int chunks = 0;
  for (auto at = r.err.find("chunk at t = "); at != std::string::npos; at = r.err.find("chunk at t = ", at + 1))
    ++chunks;
  EXPECT_GE(chunks, 2) << r.err;
  // A single motion sets nothing aside: every object but its own is left to the obstacle map.
  EXPECT_EQ(r.err.find("objects set aside"), std::string::npos);
  EXPECT_LE(chunks, kSteps / 2) << r.err;
}

TEST(CavlaCli, SimEvalEnsembledBlendsEachChunkWithTheEarlierOnesAtEveryStep) {
  REQUIRE_CORE();
  const std::string dir = (fs::path(::testing::TempDir()) / "sim_eval_ensembled").string();
  fs::remove_all(dir);
  const CliRun r = cavla_cli("--log-level debug sim eval --policy " + kDefaultModel + " --lexicon " +
                             std::string(CAVLA_CONFIG_DIR) + "/lexicon.yaml --suite " + kTabletop10 +
                             " --tasks pick_soda_can_green --trials 1 --seed 5 --max-steps 20 --execution ensembled" +
                             " --out " + dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto results = nlohmann::json::parse(std::ifstream(dir + "/results.json"));
  EXPECT_NE(results["policy"].get<std::string>().find("(ensembled)"), std::string::npos) << results["policy"];
  // A chunk spans 8 periods: from the second step on, each is blended with up to 7 earlier ones.
  EXPECT_NE(r.err.find("ensembled with 0 earlier"), std::string::npos) << r.err;
  bool overlapped = false;
  for (int n = 2; n <= 7; ++n)
    overlapped |= r.err.find("ensembled with " + std::to_string(n) + " earlier") != std::string::npos;
  EXPECT_TRUE(overlapped) << r.err;
  EXPECT_EQ(r.err.find("ensembled with 8 earlier"), std::string::npos) << r.err;
}
