// One scripted-expert episode on the bench: build the scene of a BDDL task with the Panda,
// run the expert at 20 Hz, and print what happened.
//
//   cavla_sim_01_expert_episode [TASK.bddl] [SEED]
#include <cavla_common/config.hpp>
#include <cavla_common/task.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  const std::string config = CAVLA_CONFIG_DIR;
  const std::string bddl =
      argc > 1 ? argv[1] : std::string(CAVLA_TEST_DATA_DIR) + "/tasks/tabletop10/pick_soda_can_green.bddl";
  const std::uint64_t seed = argc > 2 ? std::stoull(argv[2]) : 1;

  const auto robot = cavla::RobotModel::load(config + "/robots/panda.yaml");
  const auto catalog = cavla::Catalog::load(config + "/sim/objects.yaml");
  const auto cameras = cavla::load_cameras(config + "/cameras/tabletop.yaml");
  const cavla::TaskSpec task = cavla::load_bddl(bddl);
  const cavla::Scene scene = cavla::build_scene(task, catalog, cameras, seed, &robot);

  cavla::SimulationOptions sim_options;
  sim_options.rendering = false;
  cavla::Simulation sim(scene, robot, robot.rest_posture(), sim_options);
  cavla::ScriptedExpert expert(robot);
  cavla::RolloutOptions options;
  options.max_steps = 900;
  const auto t0 = std::chrono::steady_clock::now();
  // Print the script's progress as it goes: phase, TCP, and how far the arm lags its reference.
  std::string last;
  const bool verbose = std::getenv("CAVLA_VERBOSE") != nullptr;
  const cavla::RolloutResult r = cavla::run_rollout(sim, task, expert, options, [&](int step, const auto&) {
    if (!verbose || expert.status() == last) return;
    last = expert.status();
    const cavla::RobotState s = sim.robot_state();
    const Eigen::Vector3d fingers = s.X_BE.linear().col(1);  // the axis the fingers close along
    std::printf("  step %3d  %-40s tcp %.3f %.3f %.3f  fingers along %+.2f %+.2f  lag %.4f rad  width %.3f\n", step,
                last.c_str(), s.X_BE.translation().x(), s.X_BE.translation().y(), s.X_BE.translation().z(), fingers.x(),
                fingers.y(), (sim.reference_q() - s.q).cwiseAbs().maxCoeff(), s.gripper_width_m);
  });
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::printf("task: %s\nseed: %llu\nsuccess: %s after %d steps (%.1f s simulated, %.2f s wall)\n",
              task.language.c_str(), static_cast<unsigned long long>(seed), r.success ? "yes" : "no", r.steps,
              sim.time_s(), wall_s);
  for (const auto& p : r.goals.predicates)
    std::printf("  %s: %s\n", p.atom.c_str(), p.holds ? "holds" : "does not hold");
  if (!r.success) std::printf("failure: %s\n", r.failure.c_str());
  if (r.refused_commands > 0)
    std::printf("refused commands: %d, first: %s\n", r.refused_commands, r.first_refusal.c_str());
  for (const auto& o : scene.objects) {
    const Eigen::Vector3d p = sim.object_pose(o.name).translation();
    std::printf("  %-18s at %.3f %.3f %.3f\n", o.name.c_str(), p.x(), p.y(), p.z());
  }
  return r.success ? 0 : 1;
}
