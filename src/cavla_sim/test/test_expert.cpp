#include <gtest/gtest.h>

#include <algorithm>
#include <cavla_common/episode.hpp>
#include <cavla_sim/errors.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "bench_fixture.hpp"

namespace {

using cavla::test::kConfig;
using cavla::test::kTestData;
using cavla::test::min_jerk;
using cavla::test::setup;

const cavla::Suite& tabletop10() {
  static const cavla::Suite s = cavla::Suite::load(kConfig + "/suites/tabletop10.yaml");
  return s;
}

cavla::RolloutResult expert_episode(const std::string& bddl, std::uint64_t seed, bool record = false,
                                    int max_steps = 900) {
  const cavla::TaskSpec task = cavla::load_bddl(bddl);
  auto sim = cavla::test::simulation(task, seed, record);
  cavla::ScriptedExpert expert(setup().robot);
  cavla::RolloutOptions options;
  options.max_steps = max_steps;
  options.record = record;
  return cavla::run_rollout(*sim, task, expert, options);
}

/// FNV-1a over the bytes of every array of an episode, in a fixed order.
std::uint64_t hash_arrays(const cavla::Episode& e) {
  std::uint64_t h = 1469598103934665603ull;
  auto bytes = [&](const void* p, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) h = (h ^ static_cast<const unsigned char*>(p)[i]) * 1099511628211ull;
  };
  for (const cavla::RowMatrixXd* m : {&e.actions, &e.robot_states, &e.joint_states, &e.gripper_states, &e.ee_pos,
                                      &e.ee_ori, &e.ee_quat, &e.waypoints}) {
    bytes(m->data(), sizeof(double) * static_cast<std::size_t>(m->size()));
  }
  for (const auto& [name, a] : e.rgb) bytes(a.data.data(), a.data.size());
  for (const auto& [name, a] : e.depth) bytes(a.data.data(), a.data.size() * sizeof(float));
  for (const auto& [name, a] : e.segmentation) bytes(a.data.data(), a.data.size() * sizeof(std::int32_t));
  return h;
}

}  // namespace

TEST(ScriptedExpert, PicksUpAnObjectAndPlacesItInTheArea) {
  const auto r = expert_episode(kTestData + "/tasks/tabletop10/pick_soda_can_green.bddl", 3);
  EXPECT_TRUE(r.success) << r.failure;
  EXPECT_EQ(r.refused_commands, 0) << r.first_refusal;
}

TEST(ScriptedExpert, PlacesBothObjectsOfACompoundTask) {
  const auto r = expert_episode(kTestData + "/tasks/tabletop10/both_sugar_box_mustard_bottle_orange.bddl", 2);
  EXPECT_TRUE(r.success) << r.failure;
  ASSERT_EQ(r.goals.predicates.size(), 2u);
  EXPECT_TRUE(r.goals.predicates[0].holds && r.goals.predicates[1].holds);
}

TEST(ScriptedExpert, PutsALiberoObjectInTheBasket) {
  const auto r =
      expert_episode(kTestData + "/tasks/libero_object/pick_up_the_ketchup_and_place_it_in_the_basket.bddl", 4);
  EXPECT_TRUE(r.success) << r.failure;
}

TEST(ScriptedExpert, RefusesGoalsItCannotAchieve) {
  const auto task = cavla::parse_bddl(cavla::test::can_and_area_task(), "can.bddl");
  auto sim = cavla::test::simulation(task);
  auto open = task;
  open.goal.children[0].predicate = "Open";
  cavla::ScriptedExpert expert(setup().robot);
  EXPECT_THROW(expert.reset(open, *sim), cavla::SimError);
  // The scene builder refuses it too, before any physics runs.
  EXPECT_THROW(cavla::build_scene(open, setup().catalog, setup().cameras, 1, &setup().robot), cavla::SimError);
}

TEST(Rollout, RecordsA20HzEpisodeThatRoundTripsThroughHdf5) {
  const std::string bddl = kTestData + "/tasks/tabletop10/pick_can_of_peas_orange.bddl";
  const auto r = expert_episode(bddl, 5, true);
  ASSERT_TRUE(r.success) << r.failure;
  const cavla::Episode& e = r.episode;
  const int T = e.length();
  EXPECT_EQ(T, r.steps);
  EXPECT_EQ(e.waypoints.rows(), T);
  EXPECT_EQ(e.joint_states.cols(), 7);
  ASSERT_EQ(e.rgb.size(), 2u);
  EXPECT_EQ(e.rgb.at("agentview").shape, (std::vector<std::size_t>{static_cast<std::size_t>(T), 32, 32, 3}));
  EXPECT_EQ(e.depth.at("eye_in_hand").shape, (std::vector<std::size_t>{static_cast<std::size_t>(T), 32, 32}));
  EXPECT_EQ(e.segmentation.size(), 2u);
  // Actions are LIBERO's: normalized deltas in [-1, 1] that match the recorded motion; the
  // gripper closes (+1) at some point and is open (-1) at the start and at the end.
  EXPECT_LE(e.actions.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_EQ(e.actions(0, 6), -1.0);
  EXPECT_EQ(e.actions(T - 1, 6), -1.0);
  EXPECT_EQ(e.actions.col(6).maxCoeff(), 1.0);
  for (int t = 0; t + 1 < T; ++t) {
    const Eigen::Vector3d dp = (e.ee_pos.row(t + 1) - e.ee_pos.row(t)).transpose();
    if (dp.cwiseAbs().maxCoeff() < 0.05) {
      EXPECT_LT((dp / 0.05 - e.actions.row(t).head<3>().transpose()).norm(), 1e-9);
    }
  }
  EXPECT_EQ(e.success, true);
  EXPECT_DOUBLE_EQ(e.rewards(T - 1), 1.0);

  const std::string path = (std::filesystem::path(::testing::TempDir()) / "expert_episode.hdf5").string();
  cavla::EpisodeFileInfo info;
  info.instruction = "pick up the can of peas";
  info.cameras = setup().cameras;
  {
    cavla::EpisodeWriter w(path, info);
    w.write(e);
  }
  const cavla::Episode back = cavla::EpisodeReader(path).read(0);
  EXPECT_EQ(hash_arrays(back), hash_arrays(e));
}

TEST(Rollout, SameSeedGivesTheSameEpisodeByteForByte) {
  const std::string bddl = kTestData + "/tasks/tabletop10/pick_sugar_box_green.bddl";
  // The first 3 s (approach, descent and grasp: planning, contacts and both cameras) suffice.
  const auto a = expert_episode(bddl, 11, true, 60), b = expert_episode(bddl, 11, true, 60),
             c = expert_episode(bddl, 12, true, 60);
  ASSERT_EQ(a.episode.length(), 60);
  EXPECT_EQ(hash_arrays(a.episode), hash_arrays(b.episode));
  EXPECT_NE(hash_arrays(a.episode), hash_arrays(c.episode));
}

namespace {
/// Asks to hold the arm at every step.
class AlwaysHold : public cavla::Policy {
 public:
  std::string name() const override { return "always_hold"; }
  bool needs_images() const override { return false; }
  void reset(const cavla::TaskSpec&, const cavla::Simulation&) override {}
  cavla::PolicyCommand act(const cavla::Observation&, const cavla::Simulation&) override {
    cavla::PolicyCommand cmd;
    cmd.hold = true;
    return cmd;
  }
};

/// Holds, and has something to say about it.
class RemarkingHold : public AlwaysHold {
 public:
  std::string remarks() const override { return "stalled at t = 0.25 s"; }
};

/// Sweeps the closed hand once through the named object at 2/3 of its height, from 10 cm on
/// its near side (towards the base) to 10 cm beyond it, in two minimum-jerk legs.
class SweepThrough : public cavla::Policy {
 public:
  explicit SweepThrough(std::string object) : object_(std::move(object)) {}
  std::string name() const override { return "sweep_through"; }
  bool needs_images() const override { return false; }
  void reset(const cavla::TaskSpec&, const cavla::Simulation&) override { sent_ = false; }
  cavla::PolicyCommand act(const cavla::Observation& obs, const cavla::Simulation& sim) override {
    cavla::PolicyCommand cmd;
    cmd.gripper_width_m = 0.0;
    if (sent_) return cmd;  // the running trajectory goes on
    sent_ = true;
    const cavla::RobotModel& robot = sim.robot();
    const Eigen::Vector3d p_BO = sim.object_pose(object_).translation();
    const auto& placed = sim.scene().objects;
    const double height_m = std::find_if(placed.begin(), placed.end(), [&](const cavla::PlacedObject& o) {
                              return o.name == object_;
                            })->size_m.z();
    const Eigen::Vector3d along = Eigen::Vector3d(p_BO.x(), p_BO.y(), 0.0).normalized();
    Eigen::Isometry3d X_BE = obs.robot.X_BE;  // keeps the hand's orientation (pointing down)
    std::vector<Eigen::VectorXd> via{obs.robot.q};
    for (double side : {-0.10, 0.10}) {
      X_BE.translation() = p_BO + side * along + Eigen::Vector3d(0.0, 0.0, 2.0 * height_m / 3.0);
      via.push_back(robot.inverse_kinematics(X_BE, via.back()).q);
    }
    const double leg_s = 1.5;
    cavla::Trajectory t = min_jerk(via[0], via[1] - via[0], leg_s);
    const cavla::Trajectory through = min_jerk(via[1], via[2] - via[1], leg_s, leg_s);
    t.samples.insert(t.samples.end(), through.samples.begin() + 1, through.samples.end());
    cmd.trajectory = std::move(t);
    return cmd;
  }

 private:
  std::string object_;
  bool sent_ = false;
};

/// The "lifted X cm at most" figure of a failure message, or -1.
/// The number after `marker` in a failure message, NaN without it.
double figure_after(const std::string& failure, const std::string& marker) {
  const auto at = failure.find(marker);
  return at == std::string::npos ? std::nan("") : std::stod(failure.substr(at + marker.size()));
}
double lifted_cm(const std::string& failure) { return figure_after(failure, "lifted "); }
}  // namespace

TEST(Rollout, AnEpisodeOutOfStepsEndsWithWhatThePolicyRemarks) {
  const cavla::TaskSpec task = cavla::load_bddl(kTestData + "/tasks/tabletop10/pick_soda_can_green.bddl");
  auto sim = cavla::test::simulation(task, 3);
  RemarkingHold hold;
  cavla::RolloutOptions options;
  options.max_steps = 10;
  const cavla::RolloutResult r = cavla::run_rollout(*sim, task, hold, options);
  const std::string tail = "; the arm held at 10 of them; the policy: stalled at t = 0.25 s";
  ASSERT_GE(r.failure.size(), tail.size()) << r.failure;
  EXPECT_EQ(r.failure.substr(r.failure.size() - tail.size()), tail) << r.failure;
  // Without remarks nothing is added (the test above).
}

TEST(Rollout, AnEpisodeOutOfStepsSaysWhatBecameOfItsGoalObjectsAndHowOftenTheArmHeld) {
  const std::string bddl = kTestData + "/tasks/tabletop10/pick_soda_can_green.bddl";
  const cavla::TaskSpec task = cavla::load_bddl(bddl);
  {
    auto sim = cavla::test::simulation(task, 3);
    AlwaysHold hold;
    cavla::RolloutOptions options;
    options.max_steps = 10;
    const cavla::RolloutResult r = cavla::run_rollout(*sim, task, hold, options);
    ASSERT_FALSE(r.success);
    EXPECT_EQ(r.failure,
              "no success within 10 steps: (On soda_can_1 green_area_1) does not hold; soda_can_1 never touched by "
              "the fingers, lifted 0.0 cm at most, ends 0.0 cm from its start, standing; the arm held at 10 of "
              "them");
  }
  // The expert stopped a second before it would succeed has grasped and carried the can.
  const cavla::RolloutResult full = expert_episode(bddl, 3);
  ASSERT_TRUE(full.success) << full.failure;
  const cavla::RolloutResult cut = expert_episode(bddl, 3, false, full.steps - 20);
  ASSERT_FALSE(cut.success);
  EXPECT_NE(cut.failure.find("soda_can_1 touched"), std::string::npos) << cut.failure;
  EXPECT_GT(lifted_cm(cut.failure), 2.0) << cut.failure;
  EXPECT_NE(cut.failure.find("the arm held at 0 of them"), std::string::npos) << cut.failure;
  EXPECT_NE(cut.failure.find("start, standing"), std::string::npos) << cut.failure;
  // The expert's fingers first touch the can closing on it, centred about its axis.
  EXPECT_LT(std::abs(figure_after(cut.failure, "first touched with the TCP ")), 1.0) << cut.failure;
  EXPECT_GT(figure_after(cut.failure, "from its axis, "), 2.0) << cut.failure;  // the pads below its top
  // The pads stand as far apart as the finger joints say (2 q, the Franka Hand's 80 mm stroke):
  // they touch the 6.6 cm can at 6.6 cm.
  EXPECT_NEAR(figure_after(cut.failure, "the fingers "), 6.6, 0.2) << cut.failure;
}

TEST(Rollout, AnObjectKnockedOverIsSaidSoAndNotCountedAsLifted) {
  // The object's frame is its base centre: a bottle on its side has it 3 cm higher.
  const cavla::TaskSpec task = cavla::load_bddl(kTestData + "/tasks/tabletop10/pick_mustard_bottle_green.bddl");
  auto sim = cavla::test::simulation(task, 3);
  SweepThrough sweep("mustard_bottle_1");  // configs/sim/objects.yaml: 0.06 x 0.09 x 0.18 m
  cavla::RolloutOptions options;
  options.max_steps = 100;  // 5 s: the sweep takes 3
  const cavla::RolloutResult r = cavla::run_rollout(*sim, task, sweep, options);
  ASSERT_FALSE(r.success);
  EXPECT_NE(r.failure.find("knocked over (tilted"), std::string::npos) << r.failure;
  EXPECT_LT(lifted_cm(r.failure), 1.0) << r.failure;
}

TEST(Rollout, AnObjectSetDownOnTheWrongAreaIsSaidToBeOnIt) {
  // The expert runs the orange task in a scene whose goal is the green area: it carries the
  // mustard bottle to the orange one, as a policy that learnt "mustard -> orange" does.
  const std::string dir = kTestData + "/tasks/tabletop10/";
  const cavla::TaskSpec green = cavla::load_bddl(dir + "pick_mustard_bottle_green.bddl");
  const cavla::TaskSpec orange = cavla::load_bddl(dir + "pick_mustard_bottle_orange.bddl");
  class ExpertOf : public cavla::Policy {
   public:
    ExpertOf(const cavla::TaskSpec& task) : task_(task), expert_(setup().robot) {}
    std::string name() const override { return "expert of another task"; }
    bool needs_images() const override { return false; }
    void reset(const cavla::TaskSpec&, const cavla::Simulation& sim) override { expert_.reset(task_, sim); }
    cavla::PolicyCommand act(const cavla::Observation& obs, const cavla::Simulation& sim) override {
      return expert_.act(obs, sim);
    }

   private:
    cavla::TaskSpec task_;
    cavla::ScriptedExpert expert_;
  };
  auto sim = cavla::test::simulation(green, 3);
  ExpertOf expert(orange);
  cavla::RolloutOptions options;
  options.max_steps = 500;
  const cavla::RolloutResult r = cavla::run_rollout(*sim, green, expert, options);
  ASSERT_FALSE(r.success);
  EXPECT_NE(r.failure.find("(On mustard_bottle_1 green_area_1) does not hold"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("from its start, standing, on orange_area_1, first touched"), std::string::npos)
      << r.failure;
  EXPECT_GT(lifted_cm(r.failure), 2.0) << r.failure;
  // Still at its start, on no area: nothing said.
  auto still = cavla::test::simulation(green, 3);
  AlwaysHold hold;
  options.max_steps = 5;
  const cavla::RolloutResult held = cavla::run_rollout(*still, green, hold, options);
  EXPECT_EQ(held.failure.find(", on "), std::string::npos) << held.failure;
}

TEST(Suite, Tabletop10HasFiveSplitsOfSevenSeenAndThreeUnseen) {
  const cavla::Suite& s = tabletop10();
  EXPECT_EQ(s.tasks.size(), 30u);
  ASSERT_EQ(s.splits.size(), 5u);
  for (const auto& split : s.splits) {
    EXPECT_EQ(split.seen.size(), 7u);
    EXPECT_EQ(split.unseen.size(), 3u);
    EXPECT_FALSE(split.similar.empty());
  }
  EXPECT_EQ(s.select("unseen", 2).size(), 3u);
  EXPECT_EQ(s.select("all", 0).size(), 30u);
}

TEST(Suite, SimilarTasksAreMadeOnlyOfSeenMotions) {
  for (const auto& split : tabletop10().splits) {
    for (const auto& id : split.similar) {
      const cavla::TaskSpec task = cavla::load_bddl(tabletop10().task(id).bddl_path);
      for (const auto& atom : task.goal.children) {
        // (On a_1 orange_area_1) is the motion of pick_a_orange.
        const std::string object = atom.arguments[0].substr(0, atom.arguments[0].size() - 2);
        const std::string area = atom.arguments[1].substr(0, atom.arguments[1].find("_area"));
        const std::string single = "pick_" + object + "_" + area;
        EXPECT_NE(std::find(split.seen.begin(), split.seen.end(), single), split.seen.end())
            << id << " uses " << single;
      }
    }
  }
}

TEST(Suite, RejectsUnknownTaskIdsAndSplits) {
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "bad_suite.yaml").string();
  std::ofstream(path) << "name: bad\nrobot: " << kConfig << "/robots/panda.yaml\ncameras: " << kConfig
                      << "/cameras/tabletop.yaml\ncatalog: " << kConfig << "/sim/objects.yaml\ntasks_dir: " << kTestData
                      << "/tasks/tabletop10\ntasks:\n  - {id: a, bddl: pick_soda_can_green.bddl, kind: single}\n"
                      << "splits:\n  - {name: s, seen: [a], unseen: [b]}\n";
  try {
    cavla::Suite::load(path);
    FAIL() << "expected a ConfigError";
  } catch (const cavla::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown task id 'b'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(tabletop10().select("unseeen"), cavla::SimError);
  EXPECT_THROW(tabletop10().select("seen", 5), cavla::SimError);
}

TEST(Evaluation, WilsonIntervalMatchesKnownValues) {
  const auto all = cavla::wilson_interval(10, 10);
  EXPECT_NEAR(all[0], 0.7225, 1e-4);
  EXPECT_DOUBLE_EQ(all[1], 1.0);
  const auto half = cavla::wilson_interval(5, 10);
  EXPECT_NEAR(half[0], 0.2366, 1e-4);
  EXPECT_NEAR(half[1], 0.7634, 1e-4);
}

TEST(Evaluation, EpisodeSeedsDependOnTaskAndTrialOnly) {
  EXPECT_EQ(cavla::episode_seed(3, 4, 5), cavla::episode_seed(3, 4, 5));
  EXPECT_NE(cavla::episode_seed(3, 4, 5), cavla::episode_seed(3, 4, 6));
  EXPECT_NE(cavla::episode_seed(3, 4, 5), cavla::episode_seed(3, 5, 5));
  EXPECT_NE(cavla::episode_seed(3, 4, 5), cavla::episode_seed(4, 4, 5));
}

TEST(Evaluation, JitteredStartPosesAreSeededBoundedAndInsideTheLimits) {
  const cavla::RobotModel& robot = setup().robot;
  EXPECT_TRUE(cavla::jittered_rest_posture(robot, 7, 0.0).isApprox(robot.rest_posture()));
  EXPECT_TRUE(cavla::jittered_rest_posture(robot, 7, 0.3).isApprox(cavla::jittered_rest_posture(robot, 7, 0.3)));
  double largest = 0.0;
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    const Eigen::VectorXd q = cavla::jittered_rest_posture(robot, seed, 0.3);
    const Eigen::VectorXd d = q - robot.rest_posture();
    ASSERT_LE(d.cwiseAbs().maxCoeff(), 0.3 + 1e-12) << "seed " << seed;
    ASSERT_TRUE((q.array() >= robot.limits().position_min_rad.array() + 0.05 - 1e-12).all()) << "seed " << seed;
    ASSERT_TRUE((q.array() <= robot.limits().position_max_rad.array() - 0.05 + 1e-12).all()) << "seed " << seed;
    largest = std::max(largest, d.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(largest, 0.25);  // the draws do spread over the range
  EXPECT_FALSE(cavla::jittered_rest_posture(robot, 7, 0.3).isApprox(cavla::jittered_rest_posture(robot, 8, 0.3)));
  EXPECT_THROW(cavla::jittered_rest_posture(robot, 7, -0.1), cavla::SimError);
  EXPECT_THROW(cavla::jittered_rest_posture(robot, 7, std::nan("")), cavla::SimError);
}

namespace {
/// The expert's whole episode of `task` (scene `seed`) with the arm starting at q0.
void expect_expert_succeeds_from(const cavla::TaskSpec& task, std::uint64_t seed, const Eigen::VectorXd& q0) {
  auto sim = cavla::make_simulation(setup(), task, seed, false, q0);
  EXPECT_TRUE(sim->robot_state().q.isApprox(q0, 1e-9));
  cavla::ScriptedExpert expert(setup().robot);
  cavla::RolloutOptions options;
  options.max_steps = 900;
  const cavla::RolloutResult r = cavla::run_rollout(*sim, task, expert, options);
  EXPECT_TRUE(r.success) << r.failure;
}
}  // namespace

TEST(ScriptedExpert, SucceedsFromAJitteredStartPose) {
  const cavla::TaskSpec task = cavla::parse_bddl(cavla::test::can_and_area_task(), "can.bddl");
  expect_expert_succeeds_from(task, 11, cavla::jittered_rest_posture(setup().robot, 11, 0.3));
}

TEST(Evaluation, NearObjectStartsPutTheOpenGripperAboveTheFirstObjectWithinTheDrawnBounds) {
  const cavla::RobotModel& robot = setup().robot;
  const cavla::TaskSpec task = cavla::parse_bddl(cavla::test::can_and_area_task(), "can.bddl");
  const std::string object = task.goal.atoms().front()->arguments.front();
  const cavla::NearObjectStart where;
  int solved = 0;
  double farthest = 0.0;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    const cavla::Scene scene = cavla::build_scene(task, setup().catalog, setup().cameras, seed, &robot);
    const auto q = cavla::near_object_start(robot, scene, task, seed, where);
    if (!q) continue;
    ++solved;
    ASSERT_TRUE(robot.within_position_limits(*q)) << "seed " << seed;
    const auto o = std::find_if(scene.objects.begin(), scene.objects.end(),
                                [&](const cavla::PlacedObject& p) { return p.name == object; });
    ASSERT_NE(o, scene.objects.end());
    const Eigen::Isometry3d X_BE = robot.forward_kinematics(*q);
    const Eigen::Vector3d d = X_BE.translation() - o->X_BO.translation();
    EXPECT_LE(d.head<2>().norm(), where.max_offset_m + 1e-3) << "seed " << seed;
    const double fingertips_above_top = d.z() - 0.011 - o->size_m.z();
    EXPECT_GE(fingertips_above_top, where.min_above_top_m - 1e-3) << "seed " << seed;
    EXPECT_LE(fingertips_above_top, where.max_above_top_m + 1e-3) << "seed " << seed;
    // Pointing down as at rest, up to the yaw bound.
    const Eigen::Matrix3d R_rest = robot.forward_kinematics(robot.rest_posture()).linear();
    EXPECT_LE(Eigen::AngleAxisd(X_BE.linear() * R_rest.transpose()).angle(), where.max_yaw_rad + 1e-3);
    EXPECT_LT((X_BE.linear().col(2) - R_rest.col(2)).norm(), 1e-3) << "seed " << seed << ": not pointing down";
    farthest = std::max(farthest, d.head<2>().norm());
  }
  EXPECT_GE(solved, 36);                          // the IK rarely fails this close to the table's centre
  EXPECT_GT(farthest, 0.7 * where.max_offset_m);  // the draws do spread
  cavla::TaskSpec unknown = task;
  unknown.goal.children.front().arguments.front() = "no_such_object";
  const cavla::Scene scene = cavla::build_scene(task, setup().catalog, setup().cameras, 0, &robot);
  EXPECT_THROW(cavla::near_object_start(robot, scene, unknown, 0), cavla::SimError);
}

TEST(ScriptedExpert, SucceedsFromANearObjectStart) {
  const cavla::TaskSpec task = cavla::parse_bddl(cavla::test::can_and_area_task(), "can.bddl");
  const cavla::Scene scene = cavla::build_scene(task, setup().catalog, setup().cameras, 5, &setup().robot);
  const auto q0 = cavla::near_object_start(setup().robot, scene, task, 5);
  ASSERT_TRUE(q0.has_value());
  expect_expert_succeeds_from(task, 5, *q0);
}

namespace {
/// One 20 Hz step of `expert` on `sim`, its commands expected to be accepted.
void step_expert(cavla::ScriptedExpert& expert, cavla::Simulation& sim) {
  cavla::Observation obs;
  obs.stamp_s = sim.time_s();
  obs.robot = sim.robot_state();
  const cavla::PolicyCommand cmd = expert.act(obs, sim);
  if (cmd.trajectory) {
    EXPECT_TRUE(sim.command_trajectory(*cmd.trajectory).ok());
  }
  if (cmd.gripper_width_m) {
    EXPECT_TRUE(sim.command_gripper(*cmd.gripper_width_m).ok());
  }
  sim.advance(0.05);
}

/// Steps `expert` until its status names `phase` (at most `max_steps`), then lets the running
/// trajectory finish. False if the phase never came.
bool run_expert_until(cavla::ScriptedExpert& expert, cavla::Simulation& sim, const std::string& phase,
                      int max_steps = 400) {
  for (int step = 0; step < max_steps && expert.status().find(phase) == std::string::npos; ++step) {
    step_expert(expert, sim);
  }
  while (sim.trajectory_active()) sim.advance(0.05);
  return expert.status().find(phase) != std::string::npos;
}
}  // namespace

TEST(ScriptedExpert, TakingOverAboveTheGraspDescendsStraightInsteadOfReachingAgain) {
  const cavla::TaskSpec task = cavla::load_bddl(kTestData + "/tasks/tabletop10/pick_soda_can_green.bddl");
  auto sim = cavla::test::simulation(task, 3);
  cavla::ScriptedExpert first(setup().robot);
  first.reset(task, *sim);
  ASSERT_TRUE(run_expert_until(first, *sim, "descend"));  // the arm stands at the pre-grasp
  cavla::ScriptedExpert second(setup().robot);
  second.reset(task, *sim);
  EXPECT_NE(second.status().find("approach"), std::string::npos) << second.status();
  cavla::Observation obs;
  obs.stamp_s = sim->time_s();
  obs.robot = sim->robot_state();
  const cavla::PolicyCommand cmd = second.act(obs, *sim);
  ASSERT_TRUE(cmd.trajectory.has_value());
  EXPECT_NE(second.status().find("close"), std::string::npos)
      << "its first move was not the descent: " << second.status();
  cavla::RolloutOptions options;  // (its reset starts over from the same standstill)
  options.max_steps = 600;
  const cavla::RolloutResult r = cavla::run_rollout(*sim, task, second, options);
  EXPECT_TRUE(r.success) << r.failure;
}

TEST(ScriptedExpert, TakingOverWithTheObjectInItsFingersCarriesItOnWithoutLettingGo) {
  const cavla::TaskSpec task = cavla::load_bddl(kTestData + "/tasks/tabletop10/pick_soda_can_green.bddl");
  auto sim = cavla::test::simulation(task, 3);
  cavla::ScriptedExpert first(setup().robot);
  first.reset(task, *sim);
  ASSERT_TRUE(run_expert_until(first, *sim, "transfer"));  // grasped and lifted
  ASSERT_TRUE(sim->gripper_touches("soda_can_1"));
  cavla::ScriptedExpert second(setup().robot);
  second.reset(task, *sim);
  EXPECT_NE(second.status().find("lift"), std::string::npos) << second.status();
  // Until the object is over the place, the fingers stay closed on it.
  const double z0 = sim->object_pose("soda_can_1").translation().z();
  bool let_go = false;
  for (int step = 0; step < 300 && second.status().find("open") == std::string::npos; ++step) {
    step_expert(second, *sim);
    let_go = let_go || sim->gripper_target_m() > 0.5 * setup().robot.gripper_max_width_m();
  }
  EXPECT_FALSE(let_go);
  EXPECT_GT(z0, 0.03);  // it was lifted when the second expert took over
  cavla::RolloutOptions options;
  options.max_steps = 300;
  const cavla::RolloutResult r = cavla::run_rollout(*sim, task, second, options);
  EXPECT_TRUE(r.success) << r.failure;
}

TEST(ScriptedExpert, AGraspedObjectDoesNotSlipWhenSwungAtTheAccelerationLimit) {
  for (const char* name : {"mustard_bottle", "soda_can"}) {
    const std::string bddl = kTestData + "/tasks/tabletop10/pick_" + name + "_orange.bddl";
    const cavla::TaskSpec task = cavla::load_bddl(bddl);
    auto sim = cavla::test::simulation(task, 2);
    cavla::ScriptedExpert expert(setup().robot);
    expert.reset(task, *sim);
    // Let the expert grasp and lift the object; stop when it would start the transfer.
    ASSERT_TRUE(run_expert_until(expert, *sim, "transfer")) << name;
    const std::string object = std::string(name) + "_1";
    ASSERT_TRUE(sim->gripper_touches(object)) << name << ": not grasped";
    const Eigen::Isometry3d X_EO0 = sim->robot_state().X_BE.inverse() * sim->object_pose(object);
    // Swing the base joint by 0.5 rad and back, rest to rest, peaking at 90% of its acceleration
    // limit (minimum jerk: peak acceleration 5.77 A / T^2).
    const double a_max = 0.9 * setup().robot.limits().acceleration_rad_s2(0), A = 0.5;
    const double T = std::sqrt(5.7735 * A / a_max);
    for (double sign : {1.0, -1.0}) {
      Eigen::VectorXd dq = Eigen::VectorXd::Zero(7);
      dq(0) = sign * A;
      cavla::Trajectory t = min_jerk(sim->robot_state().q, dq, T);
      for (cavla::TrajectorySample& p : t.samples) p.gripper = 1.0;
      ASSERT_TRUE(sim->command_trajectory(t).ok());
      sim->advance(T + 0.3);
    }
    const Eigen::Isometry3d X_EO1 = sim->robot_state().X_BE.inverse() * sim->object_pose(object);
    const double slip_mm = 1e3 * (X_EO1.translation() - X_EO0.translation()).norm();
    const double turn_deg = Eigen::AngleAxisd(X_EO1.linear() * X_EO0.linear().transpose()).angle() * 180.0 / M_PI;
    EXPECT_LT(slip_mm, 3.0) << name << " moved by " << (X_EO1.translation() - X_EO0.translation()).transpose() * 1e3
                            << " mm in the TCP frame, turned " << turn_deg << " deg";
    EXPECT_LT(turn_deg, 3.0) << name;
  }
}

TEST(Evaluation, GenerateWithALeadPolicyRecordsOnlyTheExpertsPartFromTheHandover) {
  const cavla::Suite& suite = tabletop10();
  const auto it = std::find_if(suite.tasks.begin(), suite.tasks.end(),
                               [](const cavla::SuiteTask& t) { return t.id == "pick_soda_can_green"; });
  ASSERT_NE(it, suite.tasks.end());
  const std::size_t index = static_cast<std::size_t>(it - suite.tasks.begin());
  const cavla::BenchSetup bench = cavla::BenchSetup::load(suite);
  const std::string dir = (std::filesystem::temp_directory_path() / "cavla_test_lead").string();
  std::filesystem::create_directories(dir);
  // The expert itself leads: after 30 steps (1.5 s) its arm is on the way to the object.
  cavla::GenerateOptions options;
  options.episodes = 1;
  options.seed = 9;
  options.lead_policy = [](const cavla::BenchSetup& b) { return std::make_unique<cavla::ScriptedExpert>(b.robot); };
  options.handover_steps = {30, 30};
  const cavla::GenerateResult r = cavla::generate_demos(suite, index, bench, dir + "/lead.hdf5", options);
  ASSERT_EQ(r.kept, 1) << (r.failures.empty() ? "" : r.failures.front());
  EXPECT_EQ(r.handover_steps, std::vector<int>{30});
  EXPECT_EQ(r.lead_successes, 0);
  const cavla::Episode demo = cavla::EpisodeReader(dir + "/lead.hdf5").read("demo_0");
  const Eigen::VectorXd q0 = demo.joint_states.row(0).transpose();
  EXPECT_GT((q0 - bench.robot.rest_posture()).norm(), 0.05) << "the demo starts at rest, not where the lead left";
  EXPECT_TRUE(demo.success);
  // A lead that meets the goals before the handover leaves nothing to label.
  options.handover_steps = {900, 900};
  options.max_attempts = 1;
  const cavla::GenerateResult solved = cavla::generate_demos(suite, index, bench, dir + "/solved.hdf5", options);
  EXPECT_EQ(solved.kept, 0);
  EXPECT_EQ(solved.lead_successes, 1);
  options.handover_steps = {40, 30};
  EXPECT_THROW(cavla::generate_demos(suite, index, bench, dir + "/bad.hdf5", options), cavla::SimError);
  std::filesystem::remove_all(dir);
}
