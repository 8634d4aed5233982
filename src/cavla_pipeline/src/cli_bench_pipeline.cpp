// cavla bench pipeline [--checkpoint DIR|FILE] [--robot sim|recorded] [--steps N] --out F.json
// The deployed loop's step, end to end and stage by stage: the frames and joint states go over
// DDS (a robot-side participant publishes them, the policy side receives them), then the ROI,
// depth, network, smoothing and validation of PolicyStep, then the trajectory and gripper
// command are published to the robot side's controller. The robot side is the bench's simulated
// arm under that controller, run one period between steps (untimed: a robot and its cameras have
// computers of their own), or a recorded episode replayed.
#include <unistd.h>

#include <algorithm>
#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <cavla_common/episode.hpp>
#include <cavla_common/task.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <thread>

#include "cli.hpp"
#include "learned_policy.hpp"
#include "progress.hpp"

namespace cavla::cli {

void add_pipeline_bench_verb(CLI::App& bench) {
  struct Args {
    std::string checkpoint = "test_data/models/default", episode = "test_data/episodes/bench/pick_soda_can_green.hdf5",
                suite = "configs/suites/tabletop10.yaml", lexicon = "configs/lexicon.yaml",
                profiles = "configs/dds/profiles.xml", out = "bench_pipeline.json", robot = "sim";
    int steps = 150, threads = 2, domain = -1;
    std::uint64_t seed = 2000;  // demo.sh's episodes, not the evaluation's
    double rate_hz = 20.0;
  };
  auto a = std::make_shared<Args>();
  CLI::App* b =
      bench.add_subcommand("pipeline",
                           "Time the deployed loop's step end to end (loop_step_ms) and by stage (stage_<name>_ms):\n"
                           "frames_in (a recorded episode's RGB-D frames and joint states published over DDS by a\n"
                           "robot-side participant and received by the policy side), roi, depth, network, reach (the\n"
                           "obstacle map, the blocked check and OMPL when blocked), smooth, validate and publish (the\n"
                           "trajectory and gripper command to the robot side's controller). Both participants live\n"
                           "in this process, on a domain of their own. loop_step_ms counts the steps whose smoothing\n"
                           "started cold, from the measured state rather than the running trajectory (cold_starts).");
  b->add_option("--checkpoint", a->checkpoint, "Checkpoint directory or TorchScript export")
      ->capture_default_str()
      ->check(CLI::ExistingPath);
  b->add_option("--robot", a->robot,
                "sim: the bench's arm and cameras in the episode's task (its BDDL), the arm under the\n"
                "controller, so that each step hands off from the running trajectory as deployed;\n"
                "recorded: the episode's frames and joint states, never where the plan says the arm is,\n"
                "so that every step smooths from a cold start, as the first after a hold does")
      ->capture_default_str()
      ->check(CLI::IsMember({"sim", "recorded"}));
  b->add_option("--episode", a->episode, "The task (its BDDL), and with --robot recorded the frames and states")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  b->add_option("--seed", a->seed, "The simulated scene's seed (--robot sim)")->capture_default_str();
  b->add_option("--suite", a->suite, "Suite (robot, catalog)")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--steps", a->steps, "Timed steps")->capture_default_str()->check(CLI::Range(1, 100000));
  b->add_option("--threads", a->threads, "libtorch threads")->capture_default_str()->check(CLI::Range(1, 256));
  b->add_option("--rate-hz", a->rate_hz,
                "Policy steps per second, as policy.rate_hz of the deploy config (configs/deploy: 20); the\n"
                "step's smoothing budget is what the period leaves")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 1000.0));
  b->add_option("--profiles", a->profiles, "Fast DDS XML profiles (configs/dds)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  b->add_option("--domain", a->domain, "DDS domain (default: one from the process id)")->check(CLI::Range(0, 232));
  b->add_option("--out", a->out, "Output JSON")->capture_default_str();
  b->callback([a] {
    using clock = std::chrono::steady_clock;
    auto ms = [](clock::time_point t0) { return std::chrono::duration<double, std::milli>(clock::now() - t0).count(); };
    CavlaPolicy::set_threads(a->threads);
    const Suite suite = Suite::load(a->suite);
    const BenchSetup setup = BenchSetup::load(suite);
    EpisodeReader reader(a->episode);
    const EpisodeFileInfo& info = reader.info();
    const Episode e = reader.read(0);
    if (info.bddl_file_content.empty()) throw InvalidArgument(a->episode + ": no BDDL task in the file");
    // The deployed loop's rate: the 50 ms target is the period of configs/deploy's 20 Hz.
    const double period_s = 1.0 / a->rate_hz;
    PolicyStep step(setup.robot, a->checkpoint, suite.catalog_path, a->lexicon, period_s, kDefaultExecution);
    const TaskSpec task = parse_bddl(info.bddl_file_content, info.bddl_file_name);
    step.reset(task);
    const ModelOptions& model = step.policy().info().model;
    std::unique_ptr<Simulation> sim;
    if (a->robot == "sim") sim = make_simulation(setup, task, a->seed, /*rendering=*/true);

    BridgeOptions o;
    o.domain_id = a->domain >= 0 ? a->domain : 100 + static_cast<int>(::getpid() % 100);
    o.profiles_path = a->profiles;
    o.participant_name = "bench_pipeline_robot";
    Participant robot_side(o);
    o.participant_name = "bench_pipeline_policy";
    Participant policy_side(o);
    std::map<std::string, std::unique_ptr<CameraPublisher>> cam_out;
    std::map<std::string, std::unique_ptr<CameraSubscriber>> cam_in;
    for (const std::string& cam : model.cameras) {
      cam_out[cam] = std::make_unique<CameraPublisher>(robot_side, cam);
      cam_in[cam] = std::make_unique<CameraSubscriber>(policy_side, cam);
    }
    ControllerOptions co = controller_options(setup.robot);
    if (sim) co.rate_hz = 1.0 / sim->timestep_s();
    ControllerEndpoint controller(robot_side, co, sim ? sim->robot_state().q : Eigen::VectorXd(e.joint_states.row(0)));
    std::optional<double> sim_gripper_m;  // the simulation's gripper command
    // The robot side of step i, before its clock starts: one period of the simulation under the
    // controller, then its state and frames; or the recorded step.
    auto robot_input = [&](int i) {
      if (!sim) {
        PolicyInput r = recorded_input(info, e, model.cameras, i % e.length());
        r.robot.stamp_s = 1.0 + i * period_s;
        return r;
      }
      const double until_s = sim->time_s() + period_s - 0.5 * sim->timestep_s();
      while (sim->time_s() < until_s) step_under_controller(*sim, controller, setup.robot, sim_gripper_m);
      PolicyInput r;
      r.robot = sim->robot_state();
      r.robot.stamp_s = sim->time_s();
      for (const CameraModel& cam : setup.cameras) {
        if (std::find(model.cameras.begin(), model.cameras.end(), cam.name) == model.cameras.end()) continue;
        r.frames[cam.name] = sim->render(cam.name, cam.width, cam.height);
        r.frames[cam.name].stamp_s = r.robot.stamp_s;
        r.cameras[cam.name] = sim->camera_model(cam.name, cam.width, cam.height);
      }
      return r;
    };
    // Until the controller has taken the step's command (a trajectory accepted or refused, or a
    // hold), so that the next period runs it, as a controller at its own rate would at once.
    auto controller_takes = [&](double now_s, bool hold) {
      const std::size_t taken = controller.accepted() + controller.refused();
      const auto until = clock::now() + std::chrono::seconds(2);
      for (;;) {
        controller.update(now_s);
        const ControllerMode mode = controller.mode();
        if (hold ? mode == ControllerMode::kStopping || mode == ControllerMode::kHolding
                 : controller.accepted() + controller.refused() > taken)
          return;
        if (clock::now() > until) throw Error("bench pipeline: the controller did not receive the step's command");
        std::this_thread::yield();
      }
    };
    StateSubscriber state_in(policy_side);
    TrajectoryPublisher trajectories(policy_side);
    GripperPublisher gripper(policy_side);
    if (!trajectories.wait_for_subscribers(1, 5.0)) throw Error("bench pipeline: the controller never matched");
    // Discovery of the camera readers: the first frames are published until one arrives.
    std::map<std::string, std::vector<double>> stage;
    std::vector<double> loop, iterations, scales;
    int holds = 0, kept = 0, followed = 0, cold = 0;
    std::optional<Trajectory> running;  // sent last, with its stamp: sent again on a kept step
    double running_stamp_s = 0.0;
    double travel_m = 0.0;  // the TCP's path over the timed steps: the arm did move
    std::optional<Eigen::Vector3d> last_p_BE;
    ProgressBar bar("bench pipeline", a->steps);
    const int warmup = 5;
    for (int i = 0; i < a->steps + warmup; ++i) {
      const PolicyInput robot = robot_input(i);
      const double stamp = robot.robot.stamp_s;
      const auto t_frames = clock::now();
      controller.publish_state(robot.robot);
      for (const std::string& cam : model.cameras) {
        RgbdFrame f = robot.frames.at(cam);
        f.stamp_s = stamp;
        cam_out.at(cam)->publish(f, robot.cameras.at(cam));
      }
      // The policy side: the frames of this stamp, their camera models, the joint state.
      PolicyInput in;
      const auto deadline = clock::now() + std::chrono::seconds(i < warmup ? 10 : 2);
      // Polls until `arrived` holds. A volatile writer's samples from before the reader's
      // discovery are lost, so in the warm-up `resend` publishes this stamp's again every 200 ms.
      const auto await = [&](const std::string& what, const auto& arrived, const auto& resend) {
        for (auto t_sent = clock::now(); !arrived();) {
          if (clock::now() > deadline) throw Error("bench pipeline: no " + what + " arrived");
          if (i < warmup && clock::now() - t_sent > std::chrono::milliseconds(200)) {
            resend();
            t_sent = clock::now();
          }
          std::this_thread::yield();
        }
      };
      for (const std::string& cam : model.cameras) {
        await(
            "frame of camera '" + cam + "'",
            [&] {
              std::optional<RgbdFrame> f = cam_in.at(cam)->latest();
              const std::optional<CameraModel> m = cam_in.at(cam)->camera_model();
              if (!f || !m || std::abs(f->stamp_s - stamp) >= 1e-6) return false;  // stamps travel as sec + nanosec
              in.frames[cam] = std::move(*f);
              in.cameras[cam] = *m;
              return true;
            },
            [&] {
              RgbdFrame again = robot.frames.at(cam);
              again.stamp_s = stamp;
              cam_out.at(cam)->publish(again, robot.cameras.at(cam));
            });
      }
      await(
          "joint state",
          [&] {
            const std::optional<RobotState> s = state_in.latest();
            if (!s || std::abs(s->stamp_s - stamp) >= 1e-6) return false;
            in.robot = *s;
            return true;
          },
          [&] { controller.publish_state(robot.robot); });
      // The pose and gripper as the deployed loop has them: kinematics and the gripper's reading.
      in.robot.X_BE = setup.robot.forward_kinematics(in.robot.q);
      in.robot.gripper_width_m = robot.robot.gripper_width_m;
      for (auto& [cam, m] : in.cameras) m = with_extrinsics(m, robot.cameras.at(cam), in.robot.X_BE);
      const double frames_ms = ms(t_frames);
      const StepCommand cmd = step.step(in, true, t_frames);
      const auto t_publish = clock::now();
      // As `cavla run` sends (stride, the state's stamp); a kept step sends the running one again.
      const bool hold = !cmd.trajectory && !cmd.keep_running;
      if (cmd.trajectory) {
        trajectories.publish(*cmd.trajectory, kTrajectoryStride, stamp);
        running = std::move(*cmd.trajectory);
        running_stamp_s = stamp;
      } else if (cmd.keep_running) {
        ++kept;
        if (running && running_stamp_s + running->duration_s() <= stamp) running.reset();  // it ended
        if (running) trajectories.publish(*running, kTrajectoryStride, running_stamp_s);
      } else {
        trajectories.publish_hold(setup.robot.joint_names());
        step.held();
        running.reset();
        ++holds;
      }
      gripper.publish(cmd.gripper_width_m);
      const double publish_ms = ms(t_publish);
      if (sim && (hold || running)) controller_takes(stamp, hold);
      if (i < warmup) continue;  // the first steps warm caches, allocators and discovery
      stage["frames_in"].push_back(frames_ms);
      stage["roi"].push_back(cmd.times.roi_ms);
      stage["depth"].push_back(cmd.times.depth_ms);
      stage["network"].push_back(cmd.times.network_ms);
      stage["reach"].push_back(cmd.times.reach_ms);
      stage["smooth"].push_back(cmd.times.smooth_ms);
      stage["validate"].push_back(cmd.times.validate_ms);
      stage["publish"].push_back(publish_ms);
      const Eigen::Vector3d p_BE = in.robot.X_BE.translation();
      if (last_p_BE) travel_m += (p_BE - *last_p_BE).norm();
      last_p_BE = p_BE;
      followed += cmd.followed_targets;
      cold += cmd.trajectory && !cmd.warm_start;
      iterations.push_back(cmd.solver_iterations);
      scales.push_back(cmd.time_scale);
      loop.push_back(ms(t_frames));
      bar.update(i - warmup + 1);
    }
    bar.finish();
    nlohmann::json metrics;
    metrics["loop_step_ms"] = stats(loop);
    metrics["loop_step_ms"]["holds"] = holds;
    metrics["loop_step_ms"]["kept_running"] = kept;
    metrics["loop_step_ms"]["followed_targets"] = followed;
    metrics["loop_step_ms"]["cold_starts"] = cold;
    metrics["loop_step_ms"]["robot"] = a->robot;
    metrics["loop_step_ms"]["tcp_travel_m"] = travel_m;
    if (sim) metrics["loop_step_ms"]["seed"] = a->seed;
    metrics["loop_step_ms"]["rate_hz"] = a->rate_hz;
    metrics["loop_step_ms"]["checkpoint"] = a->checkpoint;
    for (const auto& [name, v] : stage) metrics["stage_" + name + "_ms"] = stats(v);
    metrics["smooth_iterations_count"] = stats(iterations);
    metrics["smooth_time_scale_x"] = stats(scales);
    const nlohmann::json out = {{"bench", "pipeline"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
