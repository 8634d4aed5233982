#include "cavla_sim/evaluation.hpp"

#include <algorithm>
#include <cavla_common/config.hpp>
#include <cavla_common/json.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "cavla_sim/errors.hpp"
#include "cavla_sim/expert.hpp"

namespace cavla {
namespace fs = std::filesystem;
namespace {

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

std::array<double, 2> wilson_interval(int successes, int trials, double z) {
  if (trials <= 0) return {0.0, 1.0};
  const double n = trials, p = successes / n, z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half = z * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n);
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

std::uint64_t episode_seed(std::uint64_t seed, std::size_t task_index, int trial) {
  return splitmix64(splitmix64(seed) ^ splitmix64(0x1000 + task_index) ^ static_cast<std::uint64_t>(trial)) >> 16;
}

BenchSetup BenchSetup::load(const Suite& suite) {
  return {RobotModel::load(suite.robot_path), Catalog::load(suite.catalog_path), load_cameras(suite.cameras_path)};
}

std::unique_ptr<Simulation> make_simulation(const BenchSetup& setup, const TaskSpec& task, std::uint64_t seed,
                                            bool rendering, const std::optional<Eigen::VectorXd>& q_initial) {
  const Scene scene = build_scene(task, setup.catalog, setup.cameras, seed, &setup.robot);
  SimulationOptions options;
  options.rendering = rendering;
  return std::make_unique<Simulation>(scene, setup.robot, q_initial ? *q_initial : setup.robot.rest_posture(), options);
}

Eigen::VectorXd jittered_rest_posture(const RobotModel& robot, std::uint64_t seed, double jitter_rad) {
  if (!(jitter_rad >= 0.0) || !std::isfinite(jitter_rad)) {
    throw SimError("start jitter must be finite and >= 0 rad, got " + std::to_string(jitter_rad));
  }
  Eigen::VectorXd q = robot.rest_posture();
  if (jitter_rad == 0.0) return q;
  std::mt19937_64 rng(splitmix64(seed ^ 0x5741525453ull));  // its own stream: the scene draws from the seed too
  std::uniform_real_distribution<double> u(-jitter_rad, jitter_rad);
  const Limits& l = robot.limits();
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    q(i) = std::clamp(q(i) + u(rng), l.position_min_rad(i) + 0.05, l.position_max_rad(i) - 0.05);
  }
  return q;
}

std::optional<Eigen::VectorXd> near_object_start(const RobotModel& robot, const Scene& scene, const TaskSpec& task,
                                                 std::uint64_t seed, const NearObjectStart& where) {
  const auto atoms = task.goal.atoms();
  if (atoms.empty() || atoms.front()->arguments.empty())
    throw SimError("near-object start: the task's goal has no atom");
  const std::string& name = atoms.front()->arguments.front();
  const auto o =
      std::find_if(scene.objects.begin(), scene.objects.end(), [&](const PlacedObject& p) { return p.name == name; });
  if (o == scene.objects.end()) throw SimError("near-object start: no object '" + name + "' in the scene");
  std::mt19937_64 rng(splitmix64(seed ^ 0x4E454152ull));  // apart from the scene's and the jitter's streams
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r = where.max_offset_m * std::sqrt(u(rng)), angle = 2.0 * M_PI * u(rng);
  const double above = where.min_above_top_m + (where.max_above_top_m - where.min_above_top_m) * u(rng);
  const double yaw = where.max_yaw_rad * (2.0 * u(rng) - 1.0);
  // The open fingertips reach 1.1 cm below the TCP (the expert's clear_height): keep them above the top.
  constexpr double kFingertipBelowTcpM = 0.011;
  Eigen::Isometry3d X_BE = robot.forward_kinematics(robot.rest_posture());
  X_BE.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * X_BE.linear();
  X_BE.translation() = o->X_BO.translation() + Eigen::Vector3d(r * std::cos(angle), r * std::sin(angle),
                                                               o->size_m.z() + above + kFingertipBelowTcpM);
  const IkResult ik = robot.inverse_kinematics(X_BE, robot.rest_posture());
  if (ik.status != IkStatus::kSolved) return std::nullopt;
  return ik.q;
}

int EvalResult::episodes() const {
  int n = 0;
  for (const auto& t : tasks) n += t.trials;
  return n;
}

namespace {
/// The file attributes of a suite task's demos and rollouts (LIBERO's plus the cameras).
EpisodeFileInfo episode_file_info(const Suite& suite, const SuiteTask& st, const TaskSpec& task,
                                  const BenchSetup& setup) {
  EpisodeFileInfo info;
  info.env_name = "cavla_sim/" + suite.name;
  info.problem_info = nlohmann::json{
      {"problem_name", task.problem_name},
      {"domain_name", "robosuite"},
      {"language_instruction",
       task.language}}.dump();
  info.bddl_file_name = st.bddl_path;
  info.bddl_file_content = read_text(st.bddl_path);
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& c : setup.cameras) cameras.push_back(c.name);
  info.env_args =
      nlohmann::json{{"suite", suite.name}, {"task", st.id}, {"control_freq", 20}, {"camera_names", cameras}}.dump();
  info.cameras = setup.cameras;
  info.instruction = task.language;
  info.task_id = st.id;
  info.depth_decimals = 4;  // 0.1 mm: a third of the file, far below the 2 mm depth accuracy
  return info;
}
}  // namespace

EvalResult evaluate(const Suite& suite, const PolicyFactory& make_policy, const EvalOptions& options) {
  if (options.trials < 1) throw SimError("trials must be >= 1, got " + std::to_string(options.trials));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<SelectedTask> selected = suite.select(options.split, options.split_index, options.only_tasks);
  const BenchSetup setup = BenchSetup::load(suite);
  std::unique_ptr<Policy> policy = options.runner ? nullptr : make_policy(setup);
  EvalResult result;
  result.suite = suite.name;
  result.policy = options.runner ? options.policy_name : policy->name();
  result.seed = options.seed;
  const int total = static_cast<int>(selected.size()) * options.trials;
  int done = 0, videos = 0, recorded = 0;
  if (options.record_episodes > 0) fs::create_directories(options.record_dir);
  for (const SelectedTask& sel : selected) {
    const std::size_t task_index = static_cast<std::size_t>(sel.task - suite.tasks.data());
    const TaskSpec task = load_bddl(sel.task->bddl_path);
    std::unique_ptr<EpisodeWriter> rollouts;  // opened at the task's first recorded trial
    TaskResult tr;
    tr.task = sel.task->id;
    tr.split = sel.split;
    tr.instruction = task.language;
    double steps = 0.0;
    for (int trial = 0; trial < options.trials; ++trial) {
      if (options.on_progress) options.on_progress(done, total, tr.task);
      const std::uint64_t seed = episode_seed(options.seed, task_index, trial);
      const bool video = videos < options.video_episodes && options.on_video;
      const bool record = !options.runner && recorded < options.record_episodes;
      auto sim = make_simulation(setup, task, seed, !policy || policy->needs_images() || video || record);
      RolloutOptions ro;
      ro.max_steps = options.max_steps.value_or(sel.task->max_steps);
      FrameCallback frames;
      if (video) {
        ++videos;
        ro.render = true;
        frames = [&, trial](int step, const std::map<std::string, RgbdFrame>& f) {
          options.on_video(tr.task, trial, step, f);
        };
      }
      ro.record = record;
      RolloutResult r;
      try {
        r = options.runner ? options.runner(*sim, task, tr.task, trial, ro, frames)
                           : run_rollout(*sim, task, *policy, ro, frames);
      } catch (const SimUnstable& e) {  // a failed trial, not a failed evaluation
        r = RolloutResult{};
        r.failure = e.what();
        r.steps = ro.max_steps;
        ro.record = false;
      }
      if (ro.record) {
        ++recorded;
        if (!rollouts) {
          const std::string path = (fs::path(options.record_dir) / (tr.task + ".hdf5")).string();
          rollouts = std::make_unique<EpisodeWriter>(path, episode_file_info(suite, *sel.task, task, setup));
          result.recordings.push_back(path);
        }
        r.episode.name = "demo_" + std::to_string(trial);
        r.episode.seed = seed;
        rollouts->write(r.episode);
      }
      ++tr.trials;
      steps += r.steps;
      if (r.success) {
        ++tr.successes;
      } else {
        tr.failures.push_back("trial " + std::to_string(trial) + " (seed " + std::to_string(seed) + "): " + r.failure);
      }
      ++done;
    }
    if (rollouts) rollouts->close();
    tr.rate = static_cast<double>(tr.successes) / tr.trials;
    tr.ci95 = wilson_interval(tr.successes, tr.trials);
    tr.mean_steps = steps / tr.trials;
    result.tasks.push_back(tr);
  }
  if (options.on_progress) options.on_progress(done, total, "");
  result.wall_s = seconds_since(t0);
  return result;
}

nlohmann::json to_json(const EvalResult& r) {
  nlohmann::json j;
  j["suite"] = r.suite;
  j["policy"] = r.policy;
  j["seed"] = r.seed;
  std::map<std::string, std::array<int, 2>> splits;  // name -> trials, successes
  nlohmann::json tasks = nlohmann::json::array();
  for (const auto& t : r.tasks) {
    splits[t.split][0] += t.trials;
    splits[t.split][1] += t.successes;
    tasks.push_back({{"task", t.task},
                     {"split", t.split},
                     {"instruction", t.instruction},
                     {"trials", t.trials},
                     {"successes", t.successes},
                     {"rate", t.rate},
                     {"ci95", {t.ci95[0], t.ci95[1]}},
                     {"mean_steps", t.mean_steps},
                     {"failures", t.failures}});
  }
  nlohmann::json s = nlohmann::json::object();
  for (const auto& [name, c] : splits) {
    const auto ci = wilson_interval(c[1], c[0]);
    s[name] = {
        {"trials", c[0]}, {"successes", c[1]}, {"rate", c[0] ? double(c[1]) / c[0] : 0.0}, {"ci95", {ci[0], ci[1]}}};
  }
  j["splits"] = s;
  j["tasks"] = tasks;
  if (!r.recordings.empty()) j["recordings"] = r.recordings;
  j["wall_s"] = r.wall_s;
  return j;
}

std::string to_markdown(const EvalResult& r) {
  std::ostringstream m;
  m.setf(std::ios::fixed);
  m.precision(1);
  m << "# " << r.suite << ": " << r.policy << " (seed " << r.seed << ")\n";
  std::map<std::string, std::vector<const TaskResult*>> by_split;
  for (const auto& t : r.tasks) by_split[t.split].push_back(&t);
  for (const auto& [split, tasks] : by_split) {
    int n = 0, k = 0;
    m << "\n## " << split
      << "\n\n| task | trials | successes | rate % | 95% CI % | mean steps |\n|---|---|---|---|---|---|\n";
    for (const TaskResult* t : tasks) {
      n += t->trials;
      k += t->successes;
      m << "| " << t->task << " | " << t->trials << " | " << t->successes << " | " << 100 * t->rate << " | "
        << 100 * t->ci95[0] << "-" << 100 * t->ci95[1] << " | " << t->mean_steps << " |\n";
    }
    const auto ci = wilson_interval(k, n);
    m << "| **all " << split << "** | " << n << " | " << k << " | " << (n ? 100.0 * k / n : 0.0) << " | " << 100 * ci[0]
      << "-" << 100 * ci[1] << " | |\n";
  }
  bool any = false;
  for (const auto& t : r.tasks) {
    for (const auto& f : t.failures) {
      if (!any) m << "\n## Failures\n\n";
      any = true;
      m << "- " << t.task << ", " << f << "\n";
    }
  }
  m << "\n" << r.episodes() << " episodes in " << r.wall_s << " s.\n";
  return m.str();
}

GenerateResult generate_demos(const Suite& suite, std::size_t task_index, const BenchSetup& setup,
                              const std::string& path, const GenerateOptions& options) {
  if (task_index >= suite.tasks.size()) throw SimError("task index " + std::to_string(task_index) + " is out of range");
  if (options.episodes < 1) throw SimError("episodes must be >= 1, got " + std::to_string(options.episodes));
  if (!(options.near_object_fraction >= 0.0 && options.near_object_fraction <= 1.0)) {
    throw SimError("near-object fraction must be in [0, 1], got " + std::to_string(options.near_object_fraction));
  }
  const auto t0 = std::chrono::steady_clock::now();
  const SuiteTask& st = suite.tasks[task_index];
  const TaskSpec task = load_bddl(st.bddl_path);
  const EpisodeFileInfo info = episode_file_info(suite, st, task, setup);
  EpisodeWriter writer(path, info);
  ScriptedExpert expert(setup.robot);
  const std::unique_ptr<Policy> lead = options.lead_policy ? options.lead_policy(setup) : nullptr;
  const auto [min_handover, max_handover] = options.handover_steps;
  if (lead && !(min_handover >= 0 && min_handover <= max_handover)) {
    throw SimError("handover steps must satisfy 0 <= min <= max, got [" + std::to_string(min_handover) + ", " +
                   std::to_string(max_handover) + "]");
  }
  GenerateResult result;
  result.task = st.id;
  result.path = path;
  // A lead policy's states are harder starts (objects pushed or knocked over): more attempts.
  const int max_attempts =
      options.max_attempts > 0 ? options.max_attempts : (options.lead_policy ? 4 : 2) * options.episodes + 10;
  while (result.kept < options.episodes && result.attempts < max_attempts) {
    if (options.on_progress) options.on_progress(result.kept, options.episodes, st.id);
    const std::uint64_t seed = episode_seed(options.seed, task_index, result.attempts);
    ++result.attempts;
    std::optional<Eigen::VectorXd> q_start;
    if (options.near_object_fraction > 0.0 &&
        static_cast<double>(splitmix64(seed ^ 0x5348415245ull) >> 11) * 0x1.0p-53 < options.near_object_fraction) {
      q_start = near_object_start(setup.robot, build_scene(task, setup.catalog, setup.cameras, seed, &setup.robot),
                                  task, seed, options.near_object);
      if (q_start) ++result.near_object_starts;
    }
    if (!q_start) q_start = jittered_rest_posture(setup.robot, seed, options.start_jitter_rad);
    auto sim = make_simulation(setup, task, seed, true, q_start);
    RolloutOptions ro;
    ro.max_steps = st.max_steps;
    int handover = 0;
    if (lead) {
      handover = min_handover + static_cast<int>(splitmix64(seed ^ 0x44414747ull) %
                                                 static_cast<std::uint64_t>(max_handover - min_handover + 1));
      RolloutOptions lead_ro = ro;
      lead_ro.max_steps = handover;
      try {
        if (run_rollout(*sim, task, *lead, lead_ro).success) {
          ++result.lead_successes;
          continue;
        }
      } catch (const SimUnstable& e) {
        result.failures.push_back("seed " + std::to_string(seed) + ": the lead policy: " + e.what());
        continue;
      }
      sim->hold();
      sim->advance(options.handover_settle_s);
    }
    ro.record = true;
    RolloutResult r = run_rollout(*sim, task, expert, ro);
    if (!r.success) {
      result.failures.push_back("seed " + std::to_string(seed) +
                                (lead ? " (handover at step " + std::to_string(handover) + ")" : "") + ": " +
                                r.failure);
      continue;
    }
    r.episode.name = "demo_" + std::to_string(result.kept);
    r.episode.seed = seed;
    writer.write(r.episode);
    if (lead) result.handover_steps.push_back(handover);
    ++result.kept;
  }
  writer.close();
  if (options.on_progress) options.on_progress(result.kept, options.episodes, st.id);
  result.success_rate = result.attempts ? static_cast<double>(result.kept) / result.attempts : 0.0;
  result.wall_s = seconds_since(t0);
  return result;
}

}  // namespace cavla
