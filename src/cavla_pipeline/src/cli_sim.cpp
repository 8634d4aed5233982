// cavla sim render   --bddl FILE [--seed S] [--size N] --out DIR        one RGB-D + segmentation frame per camera
// cavla sim generate --suite S --episodes-per-task N --out DIR --seed S [--tasks a,b]
// cavla sim eval     --policy expert --suite S --split seen|similar|unseen|all --trials N --seed S --out DIR [--video
// K] cavla bench sim    --out F.json                                        physics, rendering and generation speed
#include <unistd.h>
#include <cavla_common/config.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_sim/errors.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/expert.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cli.hpp"
#include "plot.hpp"
#ifdef CAVLA_HAVE_CORE
#include "learned_policy.hpp"
#endif
#include "progress.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {
namespace {

/// Depth as a turbo colour map (near = red), invalid pixels black; returns the valid range.
cv::Mat depth_picture(const RgbdFrame& f, double& lo, double& hi) {
  lo = 1e9, hi = 0.0;
  for (float z : f.depth.data) {
    if (z > 0.0f) lo = std::min(lo, static_cast<double>(z)), hi = std::max(hi, static_cast<double>(z));
  }
  cv::Mat gray(f.depth.height, f.depth.width, CV_8UC1), coloured;
  for (size_t i = 0; i < f.depth.data.size(); ++i) {
    const float z = f.depth.data[i];
    gray.data[i] = z > 0.0f ? static_cast<uchar>(std::lround(255.0 * (1.0 - (z - lo) / std::max(1e-6, hi - lo)))) : 0;
  }
  cv::applyColorMap(gray, coloured, cv::COLORMAP_TURBO);
  for (size_t i = 0; i < f.depth.data.size(); ++i) {
    if (!(f.depth.data[i] > 0.0f)) coloured.at<cv::Vec3b>(static_cast<int>(i)) = cv::Vec3b(0, 0, 0);
  }
  return coloured;
}

cv::Mat segmentation_picture(const RgbdFrame& f) {
  cv::Mat seg(f.rgb.height, f.rgb.width, CV_8UC3);
  for (size_t i = 0; i < f.segmentation->data.size(); ++i) {
    const int id = f.segmentation->data[i];
    const auto k = static_cast<unsigned>(id + 1);
    seg.at<cv::Vec3b>(static_cast<int>(i)) =
        id < 0 ? cv::Vec3b(0, 0, 0)
               : cv::Vec3b(static_cast<uchar>(40 + (k * 97u) % 216), static_cast<uchar>(40 + (k * 57u) % 216),
                           static_cast<uchar>(40 + (k * 171u) % 216));
  }
  return seg;
}

/// Rollout videos: every camera's RGB side by side, scaled to 256 px high, at 20 fps.
class VideoRecorder {
 public:
  explicit VideoRecorder(std::string dir) : dir_(std::move(dir)) {}
  void add(const std::string& task, int trial, const std::map<std::string, RgbdFrame>& frames) {
    const std::string key = task + "_trial" + std::to_string(trial);
    if (key != key_) {
      writer_.release();
      key_ = key;
      paths_.push_back(dir_ + "/" + key + ".mp4");
    }
    std::vector<cv::Mat> tiles;
    for (const auto& [name, f] : frames) {
      cv::Mat t;
      cv::resize(bgr_of(f), t, cv::Size(256 * f.rgb.width / f.rgb.height, 256), 0, 0, cv::INTER_NEAREST);
      cv::putText(t, name, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1);
      tiles.push_back(t);
    }
    if (tiles.empty()) return;
    cv::Mat frame;
    cv::hconcat(tiles, frame);
    if (!writer_.isOpened()) {
      writer_.open(paths_.back(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 20.0, frame.size());
      if (!writer_.isOpened()) throw Error("cannot write video '" + paths_.back() + "' (no MP4 encoder?)");
    }
    writer_.write(frame);
  }
  std::vector<std::string> finish() {
    writer_.release();
    return paths_;
  }

 private:
  std::string dir_, key_;
  cv::VideoWriter writer_;
  std::vector<std::string> paths_;
};

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

/// `execution`: how a checkpoint's chunks run (kDefaultExecution when not given); the expert
/// runs its own script and refuses one.
PolicyFactory policy_factory(const std::string& policy, const Suite& suite, const std::string& lexicon,
                             std::optional<Execution> given = std::nullopt) {
  const Execution execution = given.value_or(kDefaultExecution);
  if (policy == "expert") {
    if (given) {
      throw InvalidArgument("--execution " + std::string(to_string(*given)) +
                            " needs a checkpoint: the expert runs its own script");
    }
    return [](const BenchSetup& setup) -> std::unique_ptr<Policy> {
      return std::make_unique<ScriptedExpert>(setup.robot);
    };
  }
#ifdef CAVLA_HAVE_CORE
  if (fs::is_directory(policy) || fs::is_regular_file(policy))
    return learned_policy_factory(policy, suite.catalog_path, lexicon, RolloutOptions{}.control_period_s, execution);
  throw InvalidArgument("unknown policy '" + policy +
                        "': give 'expert' or a checkpoint directory or its TorchScript export");
#else
  (void)suite;
  (void)lexicon;
  (void)execution;
  throw InvalidArgument("unknown policy '" + policy +
                        "': this build offers 'expert' (it was built without cavla_core, so no checkpoints)");
#endif
}

}  // namespace

void add_sim_verbs(CLI::App& app) {
  CLI::App* sim =
      app.add_subcommand("sim", "The MuJoCo bench: scenes, cameras, the scripted expert, demos and evaluation");
  sim->require_subcommand(1);
  add_sim_serve_verb(*sim);

  // --- sim render
  struct RenderArgs {
    std::string bddl, out, cameras = "configs/cameras/tabletop.yaml", catalog = "configs/sim/objects.yaml",
                           robot = "configs/robots/panda.yaml", camera;
    unsigned seed = 0;
    int size = 128;
  };
  auto a = std::make_shared<RenderArgs>();
  CLI::App* render = sim->add_subcommand(
      "render",
      "Build the scene of a BDDL task with the arm at rest (objects placed from its :ranges with the\n"
      "seed), render every camera headless, and write per camera DIR/<camera>_rgb.png,\n"
      "<camera>_depth.png (turbo, near = red), <camera>_segmentation.png and <camera>_depth_m.tiff\n"
      "(float metres); plus DIR/scene.xml and DIR/render.json (backend, camera models, depth ranges,\n"
      "object placements).");
  render->add_option("--bddl", a->bddl, "BDDL task")->required()->check(CLI::ExistingFile);
  render->add_option("--out", a->out, "Output directory")->required();
  render->add_option("--cameras", a->cameras, "Camera config")->capture_default_str();
  render->add_option("--catalog", a->catalog, "Object catalog")->capture_default_str();
  render->add_option("--robot", a->robot, "Robot config")->capture_default_str();
  render->add_option("--camera", a->camera, "Render only this camera (default: every camera)");
  render->add_option("--seed", a->seed, "Placement seed")->capture_default_str();
  render->add_option("--size", a->size, "Image width and height, px")->capture_default_str()->check(CLI::Range(8, 512));
  render->callback([a] {
    const TaskSpec task = load_bddl(a->bddl);
    const RobotModel robot = RobotModel::load(a->robot);
    const BenchSetup setup{robot, Catalog::load(a->catalog), load_cameras(a->cameras)};
    auto simulation = make_simulation(setup, task, a->seed, true);
    fs::create_directories(a->out);
    std::ofstream(a->out + "/scene.xml") << simulation->scene().mjcf;
    nlohmann::json cameras = nlohmann::json::array();
    std::vector<std::string> names;
    for (const CameraModel& c : setup.cameras) names.push_back(c.name);
    if (!a->camera.empty()) names = {a->camera};  // an unknown name fails in render()
    for (const std::string& name : names) {
      const RgbdFrame f = simulation->render(name, a->size, a->size);
      const CameraModel cam = simulation->camera_model(name, a->size, a->size);
      const std::string base = a->out + "/" + name;
      cv::imwrite(base + "_rgb.png", bgr_of(f));
      cv::Mat depth(a->size, a->size, CV_32FC1, const_cast<float*>(f.depth.data.data()));
      cv::imwrite(base + "_depth_m.tiff", depth);
      double lo = 0.0, hi = 0.0;
      cv::imwrite(base + "_depth.png", depth_picture(f, lo, hi));
      cv::imwrite(base + "_segmentation.png", segmentation_picture(f));
      cameras.push_back({{"name", cam.name},
                         {"width", cam.width},
                         {"height", cam.height},
                         {"fx", cam.fx},
                         {"fy", cam.fy},
                         {"cx", cam.cx},
                         {"cy", cam.cy},
                         {"depth_min_m", lo},
                         {"depth_max_m", hi}});
    }
    nlohmann::json objects = nlohmann::json::array();
    for (const auto& o : simulation->scene().objects) {
      const Eigen::Vector3d p = o.X_BO.translation();
      objects.push_back({{"name", o.name}, {"type", o.type}, {"xyz", {p.x(), p.y(), p.z()}}});
    }
    const nlohmann::json out = {
        {"backend", simulation->render_backend()}, {"cameras", cameras}, {"objects", objects}, {"seed", a->seed}};
    std::ofstream(a->out + "/render.json") << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });

  // --- sim generate
  struct GenerateArgs {
    std::string suite, out, tasks;
    int episodes = 50;
    std::uint64_t seed = 0;
    double start_jitter = 0.0;
    double near_object = 0.0;
    std::string lead_policy, lexicon = "configs/lexicon.yaml";
    std::vector<int> handover{20, 300};
  };
  auto g = std::make_shared<GenerateArgs>();
  CLI::App* generate =
      sim->add_subcommand("generate",
                          "Record scripted-expert demonstrations of a suite's tasks: DIR/<task>.hdf5 per task, in the\n"
                          "LIBERO layout plus depth, segmentation and SE(3) waypoints (see the design brief). Only\n"
                          "successful demos are kept; DIR/generate.json reports attempts and success rate per task.");
  generate->add_option("--suite", g->suite, "Suite config (configs/suites/*.yaml)")
      ->required()
      ->check(CLI::ExistingFile);
  generate->add_option("--episodes-per-task", g->episodes, "Successful demos per task")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  generate->add_option("--out", g->out, "Output directory")->required();
  generate->add_option("--seed", g->seed, "Seed of the episode seeds")->capture_default_str();
  generate->add_option("--tasks", g->tasks, "Only these task ids (comma-separated)");
  generate
      ->add_option("--start-jitter", g->start_jitter,
                   "Each demo starts at the rest posture with every joint moved by a seeded uniform draw\n"
                   "in [-RAD, RAD] (0: the rest posture)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  generate
      ->add_option("--near-object", g->near_object,
                   "This share of the demos (a seeded draw each) starts instead with the open fingertips 2-14 cm\n"
                   "above the top of the object the task picks first, up to 10 cm off its axis: the expert's\n"
                   "recovery from where a policy comes close but off (0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  generate->add_option("--lead-policy", g->lead_policy,
                       "DAgger: each attempt first runs this policy (a checkpoint) for a seeded number of steps\n"
                       "(--handover), then the expert takes over from the state it reached; only the expert's part\n"
                       "is recorded, labelling the policy's own states");
  generate->add_option("--handover", g->handover, "With --lead-policy: the handover step is uniform in MIN,MAX")
      ->expected(2)
      ->delimiter(',')
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  generate->add_option("--lexicon", g->lexicon, "Synonyms of types (the lead policy's ROI)")->capture_default_str();
  generate->callback([g] {
    const Suite suite = Suite::load(g->suite);
    const std::vector<std::string> only = split_list(g->tasks);
    const std::vector<SelectedTask> selected = suite.select("all", 0, only);
    const BenchSetup setup = BenchSetup::load(suite);
    fs::create_directories(g->out);
    nlohmann::json report = {{"suite", suite.name},
                             {"seed", g->seed},
                             {"start_jitter_rad", g->start_jitter},
                             {"near_object_fraction", g->near_object},
                             {"tasks", nlohmann::json::array()}};
    if (!g->lead_policy.empty()) {
      report["lead_policy"] = g->lead_policy;
      report["handover_steps"] = g->handover;
    }
    const PolicyFactory lead =
        g->lead_policy.empty() ? PolicyFactory{} : policy_factory(g->lead_policy, suite, g->lexicon);
    ProgressBar bar("sim generate", static_cast<int>(selected.size()) * g->episodes);
    int base = 0;
    for (const SelectedTask& s : selected) {
      GenerateOptions options;
      options.episodes = g->episodes;
      options.seed = g->seed;
      options.start_jitter_rad = g->start_jitter;
      options.near_object_fraction = g->near_object;
      options.lead_policy = lead;
      if (g->handover[0] > g->handover[1]) throw InvalidArgument("--handover: MIN must not exceed MAX");
      options.handover_steps = {g->handover[0], g->handover[1]};
      options.on_progress = [&](int done, int, const std::string& task) { bar.update(base + done, task); };
      const std::size_t index = static_cast<std::size_t>(s.task - suite.tasks.data());
      const GenerateResult r = generate_demos(suite, index, setup, g->out + "/" + s.task->id + ".hdf5", options);
      base += g->episodes;
      report["tasks"].push_back({{"task", r.task},
                                 {"path", r.path},
                                 {"kept", r.kept},
                                 {"attempts", r.attempts},
                                 {"near_object_starts", r.near_object_starts},
                                 {"lead_successes", r.lead_successes},
                                 {"handover_steps", r.handover_steps},
                                 {"success_rate", r.success_rate},
                                 {"wall_s", r.wall_s},
                                 {"failures", r.failures}});
      if (r.kept < g->episodes) {
        bar.finish();
        std::ofstream(g->out + "/generate.json") << report.dump(2) << "\n";
        throw Error("task " + r.task + ": only " + std::to_string(r.kept) + " of " + std::to_string(g->episodes) +
                    " demos succeeded in " + std::to_string(r.attempts) + " attempts (see generate.json)");
      }
    }
    bar.finish();
    std::ofstream(g->out + "/generate.json") << report.dump(2) << "\n";
    std::cout << report.dump(2) << "\n";
  });

  // --- sim eval
  struct EvalArgs {
    std::string suite, out, policy = "expert", split = "all", tasks, lexicon = "configs/lexicon.yaml";
    std::string transport = "inproc", config = "configs/deploy/sim_dds.yaml", execution;
    int trials = 10, split_index = 0, video = 0, record = 0, max_steps = 0, domain = -1;
    std::uint64_t seed = 0;
  };
  auto e = std::make_shared<EvalArgs>();
  CLI::App* eval = sim->add_subcommand(
      "eval",
      "Closed-loop success evaluation on the bench: every selected task, N seeded trials. Writes\n"
      "DIR/results.json (per split and per task: trials, successes, rate, Wilson 95% interval,\n"
      "mean episode length) and DIR/results.md (a table per split); --video K records the first K\n"
      "episodes as MP4 (all cameras side by side) in DIR/videos/; --record K writes them as\n"
      "demos in DIR/rollouts/<task>.hdf5 (failures too), for cavla replay --policy and cavla train.\n"
      "--transport dds runs each episode as deployed: this process serves the bench over DDS in\n"
      "real time (as cavla sim serve) and `cavla run` is the policy side in another process; its\n"
      "log, summary and stderr per episode go to DIR/dds/. inproc (the default) steps the bench\n"
      "and the policy in lockstep in this process, the fast path for large evaluations.");
  eval->add_option("--policy", e->policy,
                   "expert, or a checkpoint directory (cavla train) or its TorchScript export (cavla export)")
      ->capture_default_str();
  eval->add_option("--lexicon", e->lexicon, "Synonyms of types (a checkpoint's entities)")->capture_default_str();
  eval->add_option("--max-steps", e->max_steps, "Step budget per episode (default: the suite's)")
      ->check(CLI::Range(1, 100000));
  eval->add_option("--suite", e->suite, "Suite config")->required()->check(CLI::ExistingFile);
  eval->add_option("--split", e->split, "seen, similar, unseen or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"seen", "similar", "unseen", "all"}));
  eval->add_option("--split-index", e->split_index, "Which of the suite's splits")->capture_default_str();
  eval->add_option("--trials", e->trials, "Trials per task")->capture_default_str()->check(CLI::Range(1, 100000));
  eval->add_option("--seed", e->seed, "Seed of the episode seeds")->capture_default_str();
  eval->add_option("--tasks", e->tasks, "Only these task ids (comma-separated)");
  eval->add_option("--video", e->video, "Record the first K episodes")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  eval->add_option("--record", e->record, "Record the first K episodes as HDF5 demos")
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  eval->add_option("--transport", e->transport, "inproc (lockstep, fast) or dds (two processes, real time)")
      ->capture_default_str()
      ->check(CLI::IsMember({"inproc", "dds"}));
  eval->add_option("--config", e->config, "With --transport dds: the deploy config (dds, controller, policy blocks)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  eval->add_option("--domain", e->domain, "With --transport dds: override the config's DDS domain")
      ->check(CLI::Range(0, 232));
  eval->add_option("--execution", e->execution,
                   "How a checkpoint's chunks run: closed_loop (replan every step, each chunk replacing the "
                   "running one), ensembled (replan every step, each chunk blended with the earlier ones, as "
                   "ACT's temporal ensembling) or open_loop (each chunk to its end, the paper's way). Default: "
                   "ensembled in process, the deploy config's policy.execution over DDS")
      ->check(CLI::IsMember({"closed_loop", "ensembled", "open_loop"}));
  eval->add_option("--out", e->out, "Output directory")->required();
  eval->callback([e] {
    const Suite suite = Suite::load(e->suite);
    fs::create_directories(e->out);
    EvalOptions options;
    options.split = e->split;
    options.split_index = e->split_index;
    options.only_tasks = split_list(e->tasks);
    options.trials = e->trials;
    options.seed = e->seed;
    options.video_episodes = e->video;
    options.record_episodes = e->record;
    options.record_dir = e->out + "/rollouts";
    if (e->max_steps > 0) options.max_steps = e->max_steps;
    std::unique_ptr<VideoRecorder> videos;
    if (e->video > 0) {
      fs::create_directories(e->out + "/videos");
      videos = std::make_unique<VideoRecorder>(e->out + "/videos");
      options.on_video = [&](const std::string& task, int trial, int, const std::map<std::string, RgbdFrame>& f) {
        videos->add(task, trial, f);
      };
    }
    ProgressBar bar("sim eval", 1);
    bool started = false;
    options.on_progress = [&](int done, int total, const std::string& task) {
      if (!started) bar = ProgressBar("sim eval", total), started = true;
      bar.update(done, task);
    };
    PolicyFactory factory;
    std::optional<Execution> execution;
    if (!e->execution.empty()) execution = parse_execution(e->execution, "--execution");
    if (e->transport == "dds") {
      if (e->policy == "expert") {
        throw InvalidArgument(
            "--transport dds needs --policy CHECKPOINT: the expert reads the bench's ground truth "
            "and has no DDS side");
      }
      if (!fs::exists(e->policy)) throw InvalidArgument("--policy '" + e->policy + "' does not exist");
      if (e->record > 0) throw InvalidArgument("--record needs --transport inproc");
      DdsEpisodeOptions dds;
      dds.config = e->config;
      dds.suite = e->suite;
      dds.checkpoint = e->policy;
      dds.executable = fs::read_symlink("/proc/self/exe").string();
      dds.log_dir = e->out + "/dds";
      dds.domain = e->domain;
      dds.execution = execution;
      options.runner = dds_episode_runner(dds);
      options.policy_name = "checkpoint:" + e->policy + " over DDS" +
                            execution_suffix(execution ? *execution : deployed_execution(e->config));
    } else {
      factory = policy_factory(e->policy, suite, e->lexicon, execution);
    }
    const EvalResult r = evaluate(suite, factory, options);
    bar.finish();
    nlohmann::json j = to_json(r);
    if (videos) j["videos"] = videos->finish();
    std::ofstream(e->out + "/results.json") << j.dump(2) << "\n";
    std::ofstream(e->out + "/results.md") << to_markdown(r);
    std::cout << to_markdown(r);
  });
}

void add_sim_bench_verb(CLI::App& bench) {
  struct Args {
    std::string out = "bench_sim.json", suite = "configs/suites/tabletop10.yaml", task = "pick_soda_can_green";
    double seconds = 20.0;
    int demos = 50;
  };
  auto a = std::make_shared<Args>();
  CLI::App* sim = bench.add_subcommand(
      "sim",
      "Speed of the bench: physics plus control without rendering (physics_realtime_x), with both\n"
      "cameras' RGB-D at 20 Hz (render_2cam_20hz_realtime_x, render_frame_ms), and the time to\n"
      "record N expert demos of one task (generate_50_demos_min, scaled to 50 when N differs).");
  sim->add_option("--out", a->out, "Output JSON")->capture_default_str();
  sim->add_option("--suite", a->suite, "Suite config")->capture_default_str()->check(CLI::ExistingFile);
  sim->add_option("--task", a->task, "Task id of the suite")->capture_default_str();
  sim->add_option("--seconds", a->seconds, "Simulated seconds per speed measurement")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 600.0));
  sim->add_option("--demos", a->demos, "Demos to record for the generation figure (0: skip)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  sim->callback([a] {
    using clock = std::chrono::steady_clock;
    const Suite suite = Suite::load(a->suite);
    const SuiteTask& st = suite.task(a->task);
    const TaskSpec task = load_bddl(st.bddl_path);
    const BenchSetup setup = BenchSetup::load(suite);
    nlohmann::json metrics;
    // The expert's motion, replayed: physics + control on a moving arm with contacts.
    auto timed_rollout = [&](bool render, std::vector<double>* frame_ms) {
      auto simulation = make_simulation(setup, task, 1, render);
      ScriptedExpert expert(setup.robot);
      expert.reset(task, *simulation);
      const int substeps = static_cast<int>(std::lround(0.05 / simulation->timestep_s()));
      double wall = 0.0;
      while (simulation->time_s() < a->seconds) {
        Observation obs;
        obs.stamp_s = simulation->time_s();
        obs.robot = simulation->robot_state();
        const PolicyCommand cmd = expert.act(obs, *simulation);  // planning is not timed
        if (cmd.trajectory) simulation->command_trajectory(*cmd.trajectory);
        if (cmd.gripper_width_m) simulation->command_gripper(*cmd.gripper_width_m);
        const auto t0 = clock::now();
        if (render) {
          for (const CameraModel& c : setup.cameras) {
            const auto r0 = clock::now();
            simulation->render(c.name, c.width, c.height);
            frame_ms->push_back(std::chrono::duration<double, std::milli>(clock::now() - r0).count());
          }
        }
        simulation->step(substeps);
        wall += std::chrono::duration<double>(clock::now() - t0).count();
      }
      return simulation->time_s() / wall;
    };
    std::cerr << "bench sim: physics ..." << std::flush;
    metrics["physics_realtime_x"] = {{"value", timed_rollout(false, nullptr)}, {"simulated_s", a->seconds}};
    std::cerr << " rendering ..." << std::flush;
    std::vector<double> frame_ms;
    metrics["render_2cam_20hz_realtime_x"] = {{"value", timed_rollout(true, &frame_ms)}, {"simulated_s", a->seconds}};
    metrics["render_frame_ms"] = stats(frame_ms);
    std::cerr << "\n";
    if (a->demos > 0) {
      const std::string tmp =
          (fs::temp_directory_path() / ("cavla_bench_sim_" + std::to_string(::getpid()) + ".hdf5")).string();
      GenerateOptions options;
      options.episodes = a->demos;
      options.seed = 7;
      ProgressBar bar("bench sim: generate", a->demos);
      options.on_progress = [&](int done, int, const std::string&) { bar.update(done); };
      const GenerateResult r =
          generate_demos(suite, static_cast<std::size_t>(&st - suite.tasks.data()), setup, tmp, options);
      bar.finish();
      const double bytes = static_cast<double>(fs::file_size(tmp));
      fs::remove(tmp);
      metrics["generate_50_demos_min"] = {{"value", r.wall_s / 60.0 * 50.0 / a->demos},
                                          {"demos", r.kept},
                                          {"attempts", r.attempts},
                                          {"success_rate", r.success_rate},
                                          {"measured_min", r.wall_s / 60.0},
                                          {"file_mb", bytes / 1e6}};
    }
    const nlohmann::json out = {{"bench", "sim"}, {"machine", machine_json()}, {"task", a->task}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
