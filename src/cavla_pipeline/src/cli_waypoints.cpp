// cavla waypoints smooth --in waypoints.csv --out trajectory.csv [--robot YAML] [--mode joint|cartesian]
// cavla bench waypoints --out F.json      smoothing time, tracking error, hand-off, validator
#include <algorithm>
#include <cavla_common/errors.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_waypoints/reach.hpp>
#include <cavla_waypoints/reference_path.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <cavla_waypoints/validator.hpp>
#include <chrono>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "cli.hpp"

namespace cavla::cli {
namespace {

/// The rows of a numeric CSV (a first line starting with a letter is a header; lines starting
/// with '#' are comments), each with exactly `columns` numbers; `layout` names them in errors.
std::vector<std::vector<double>> read_numeric_csv(const std::string& path, std::size_t columns,
                                                  const std::string& layout) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read '" + path + "'");
  std::vector<std::vector<double>> rows;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#' || (line_no == 1 && std::isalpha(static_cast<unsigned char>(line[0])))) continue;
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(ss, cell, ',')) {
      try {
        v.push_back(std::stod(cell));
      } catch (const std::exception&) {
        throw ParseError(path, line_no, 1, "expected a number, found '" + cell + "'");
      }
    }
    if (v.size() != columns) {
      throw ParseError(
          path, line_no, 1,
          "expected " + std::to_string(columns) + " columns " + layout + ", found " + std::to_string(v.size()));
    }
    rows.push_back(std::move(v));
  }
  return rows;
}

/// Reads `t,x,y,z,qw,qx,qy,qz,gripper` rows (a header line is allowed).
ActionChunk read_waypoints_csv(const std::string& path) {
  const auto rows = read_numeric_csv(path, 9, "t,x,y,z,qw,qx,qy,qz,gripper");
  if (rows.empty()) throw Error(path + ": no waypoints");
  ActionChunk chunk;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const Eigen::Map<const Eigen::VectorXd> row(rows[k].data() + 1, 8);
    chunk.waypoints.push_back(Waypoint::from_row(row, rows[k][0], path + " row " + std::to_string(k)));
  }
  chunk.period_s = rows.size() > 1 ? rows[1][0] - rows[0][0] : rows[0][0];
  return chunk;
}

/// A seeded random feasible chunk: minimum-jerk motion of up to `reach_m` from the pose at q.
ActionChunk random_chunk(const RobotModel& robot, const Eigen::VectorXd& q, std::mt19937& rng, double reach_m) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d dp = reach_m * Eigen::Vector3d(u(rng), u(rng), u(rng));
  return min_jerk_chunk(robot.forward_kinematics(q), dp, 8, 0.2 * u(rng));
}

}  // namespace

void write_trajectory_csv(const std::string& path, const Trajectory& t, int joints) {
  std::ofstream out(path);
  if (!out) throw Error("cannot write '" + path + "'");
  out << "t";
  for (const char* name : {"q", "dq", "ddq"}) {
    for (int j = 1; j <= joints; ++j) out << "," << name << j;
  }
  out << ",x,y,z,qw,qx,qy,qz,gripper\n";
  out.precision(10);
  for (const auto& s : t.samples) {
    out << s.t_s;
    for (const Eigen::VectorXd* v : {&s.q, &s.dq, &s.ddq}) {
      for (Eigen::Index j = 0; j < v->size(); ++j) out << "," << (*v)(j);
    }
    const Eigen::Quaterniond q = canonical(Eigen::Quaterniond(s.X_BE.linear()));
    out << "," << s.X_BE.translation().x() << "," << s.X_BE.translation().y() << "," << s.X_BE.translation().z() << ","
        << q.w() << "," << q.x() << "," << q.y() << "," << q.z() << "," << s.gripper << "\n";
  }
}

Trajectory read_trajectory_csv(const std::string& path, const std::vector<std::string>& joint_names) {
  const std::size_t n = joint_names.size();
  const auto rows = read_numeric_csv(
      path, 1 + 3 * n + 8, "(t, q, dq, ddq of " + std::to_string(n) + " joints, x, y, z, qw, qx, qy, qz, gripper)");
  Trajectory t;
  t.joint_names = joint_names;
  for (const std::vector<double>& v : rows) {
    TrajectorySample s;
    s.t_s = v[0];
    const auto col = [&](std::size_t first) {
      return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data() + first, static_cast<Eigen::Index>(n)));
    };
    s.q = col(1);
    s.dq = col(1 + n);
    s.ddq = col(1 + 2 * n);
    const std::size_t p = 1 + 3 * n;
    s.X_BE.translation() = Eigen::Vector3d(v[p], v[p + 1], v[p + 2]);
    s.X_BE.linear() = Eigen::Quaterniond(v[p + 3], v[p + 4], v[p + 5], v[p + 6]).normalized().toRotationMatrix();
    s.gripper = v[p + 7];
    t.samples.push_back(std::move(s));
  }
  if (t.samples.empty()) throw Error(path + ": no trajectory samples");
  if (t.samples.size() > 1) t.sample_period_s = t.samples[1].t_s - t.samples[0].t_s;
  try {
    t.validate();
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(path + ": " + e.what());
  }
  return t;
}

/// Percentile statistics in the design brief's metric shape.
nlohmann::json stats(std::vector<double> v) {
  if (v.empty()) return {{"n", 0}};
  std::sort(v.begin(), v.end());
  auto pct = [&](double p) { return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))]; };
  double sum = 0.0;
  for (double x : v) sum += x;
  return {{"p50", pct(0.5)}, {"p99", pct(0.99)},       {"min", v.front()},
          {"max", v.back()}, {"mean", sum / v.size()}, {"n", v.size()}};
}

/// The "machine" block of every bench JSON.
nlohmann::json machine_json() {
  std::string cpu = "unknown";
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  return {{"cores", std::thread::hardware_concurrency()}, {"cpu", cpu}, {"build_type", CAVLA_BUILD_TYPE}};
}

void add_waypoints_verbs(CLI::App& app) {
  CLI::App* wp = app.add_subcommand("waypoints", "Smooth SE(3) waypoints into dense, limit-respecting trajectories");
  wp->require_subcommand(1);
  struct SmoothArgs {
    std::string in, out, robot = "configs/robots/panda.yaml", mode = "joint";
    bool intermediate = false;
  };
  auto a = std::make_shared<SmoothArgs>();
  CLI::App* smooth = wp->add_subcommand(
      "smooth",
      "Smooth waypoints (CSV t,x,y,z,qw,qx,qy,qz,gripper) from rest at the IK solution of the first\n"
      "waypoint's neighbourhood; write t, q1..qN, dq, ddq, x, y, z, qw, qx, qy, qz, gripper at 1 kHz.\n"
      "Prints status, time scale and tracking errors as JSON. Exits 1 when the result is refused.");
  smooth->add_option("--in", a->in, "Waypoint CSV")->required()->check(CLI::ExistingFile);
  smooth->add_option("--out", a->out, "Trajectory CSV")->required();
  smooth->add_option("--robot,--limits", a->robot, "Robot config (URDF + limits)")->capture_default_str();
  smooth->add_option("--mode", a->mode, "joint or cartesian")
      ->capture_default_str()
      ->check(CLI::IsMember({"joint", "cartesian"}));
  smooth->add_flag("--intermediate", a->intermediate, "Do not end at rest (an intermediate chunk)");
  smooth->callback([a] {
    const RobotModel robot = RobotModel::load(a->robot);
    const ActionChunk chunk = read_waypoints_csv(a->in);
    // Start at rest at the IK solution of the pose the chunk starts from (its first waypoint).
    const IkResult ik = robot.inverse_kinematics(chunk.waypoints.front().X_BE, robot.rest_posture());
    if (ik.status != IkStatus::kSolved) {
      throw InvalidArgument(a->in + ": the first waypoint is unreachable (IK " + to_string(ik.status) + ", " +
                            std::to_string(ik.position_error_m * 1e3) + " mm off)");
    }
    SmoothingRequest req;
    req.options.mode = smoothing_mode_from_string(a->mode);
    req.options.final_chunk = !a->intermediate;
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(robot.num_joints());
    req.current = req.options.mode == SmoothingMode::kJoint
                      ? SmoothingRequest::joint_state(ik.q, zero, zero, chunk.waypoints.front().gripper)
                      : SmoothingRequest::cartesian_state(chunk.waypoints.front().X_BE, Vector6d::Zero(),
                                                          chunk.waypoints.front().gripper);
    req.chunk = chunk;
    const WaypointSmoother smoother(robot);
    const SmoothingResult r = smoother.smooth(req);
    nlohmann::json out = {{"status", to_string(r.status)},
                          {"message", r.message},
                          {"time_scale", r.time_scale},
                          {"samples", r.trajectory.samples.size()},
                          {"tracking_error_mm", r.max_position_error_m * 1e3},
                          {"tracking_error_deg", r.max_rotation_error_rad * 180.0 / M_PI},
                          {"iterations", r.iterations},
                          {"solve_time_ms", r.solve_time_ms}};
    if (r.ok()) {
      const auto v = validate_trajectory(r.trajectory, robot.limits(),
                                         req.options.mode == SmoothingMode::kJoint
                                             ? std::optional<JointStart>(JointStart{ik.q, zero, zero})
                                             : std::nullopt);
      out["validation"] = v.message();
      if (v.valid)
        write_trajectory_csv(a->out, r.trajectory, req.options.mode == SmoothingMode::kJoint ? robot.num_joints() : 0);
      std::cout << out.dump(2) << "\n";
      if (!v.valid) throw Error("trajectory refused: " + v.message());
      return;
    }
    std::cout << out.dump(2) << "\n";
    throw Error("smoothing " + std::string(to_string(r.status)) + ": " + r.message);
  });
}

void add_bench_verbs(CLI::App& app) {
  CLI::App* bench =
      app.add_subcommand("bench", "Measure the targets of the issues; writes the design brief's JSON shape");
  bench->require_subcommand(1);
  struct BenchArgs {
    std::string out = "bench_waypoints.json", robot = "configs/robots/panda.yaml";
    int chunks = 100, validator_chunks = 1000;
    unsigned seed = 1;
  };
  auto a = std::make_shared<BenchArgs>();
  CLI::App* wp = bench->add_subcommand(
      "waypoints",
      "Smoothing time of 8-waypoint chunks (joint and Cartesian), tracking error, chunk hand-off\n"
      "continuity, and the validator on random feasible and infeasible chunks (seeded).");
  wp->add_option("--out", a->out, "Output JSON")->capture_default_str();
  wp->add_option("--robot", a->robot, "Robot config")->capture_default_str();
  wp->add_option("--chunks", a->chunks, "Chunks per timing metric")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  wp->add_option("--validator-chunks", a->validator_chunks, "Random chunks for the validator metric")
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  wp->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  wp->callback([a] {
    const RobotModel robot = RobotModel::load(a->robot);
    const WaypointSmoother smoother(robot);
    std::mt19937 rng(a->seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(robot.num_joints());
    auto random_q = [&] {
      Eigen::VectorXd q = robot.rest_posture();
      for (int i = 0; i < q.size(); ++i) q(i) += 0.3 * u(rng);
      return q;
    };
    std::vector<double> joint_ms, cart_ms, err_mm, err_deg, handoff;
    const int total = 2 * a->chunks + a->validator_chunks;
    int done = 0;
    auto progress = [&] {
      ++done;
      if (done % 10 == 0 || done == total) std::cerr << "\rbench waypoints: " << done << "/" << total << std::flush;
    };
    // Closed-loop replanning along seeded smooth paths: a chunk every policy period, smoothed
    // from the exact state at the hand-off and warm-started. The first chunk of a path starts
    // cold (IK guess) and is timed separately.
    std::vector<double> cold_ms, iterations;
    const double period_s = 0.05;
    for (int path_index = 0; static_cast<int>(joint_ms.size()) < a->chunks; ++path_index) {
      const Eigen::VectorXd q = random_q();
      const auto path = ReferencePath::random(robot.forward_kinematics(q), a->seed * 1000u + path_index);
      SmoothingRequest req;
      req.current = SmoothingRequest::joint_state(q, zero, zero);
      req.chunk = path.chunk(0.0);
      auto t0 = std::chrono::steady_clock::now();
      SmoothingResult previous = smoother.smooth(req);
      cold_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      for (int step = 1; step <= 10 && previous.ok() && static_cast<int>(joint_ms.size()) < a->chunks; ++step) {
        req.current = previous.state_at(period_s, 0.0);
        req.chunk = path.chunk(step * period_s);
        req.warm_start = previous.spline;
        req.warm_start_offset_s = period_s;
        t0 = std::chrono::steady_clock::now();
        SmoothingResult next = smoother.smooth(req);
        joint_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        iterations.push_back(next.iterations);
        progress();
        if (!next.ok()) break;
        err_mm.push_back(next.max_position_error_m * 1e3);
        err_deg.push_back(next.max_rotation_error_rad * 180.0 / M_PI);
        const TrajectorySample& a_end = previous.trajectory.samples[50];
        const TrajectorySample& b0 = next.trajectory.samples.front();
        handoff.push_back(std::max({(a_end.q - b0.q).cwiseAbs().maxCoeff(), (a_end.dq - b0.dq).cwiseAbs().maxCoeff(),
                                    (a_end.ddq - b0.ddq).cwiseAbs().maxCoeff()}));
        previous = std::move(next);
      }
    }
    for (int i = 0; i < a->chunks; ++i) {
      const Eigen::VectorXd q = random_q();
      const Eigen::Isometry3d X0 = robot.forward_kinematics(q);
      SmoothingRequest req;
      req.options.mode = SmoothingMode::kCartesian;
      req.current = SmoothingRequest::cartesian_state(X0, Vector6d::Zero());
      req.chunk = random_chunk(robot, q, rng, 0.05);
      const auto t0 = std::chrono::steady_clock::now();
      (void)smoother.smooth(req);
      cart_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      progress();
    }
    long accepted_violating = 0, slowed = 0, refused = 0, solved = 0;
    for (int i = 0; i < a->validator_chunks; ++i) {
      const Eigen::VectorXd q = random_q();
      SmoothingRequest req;
      req.current = SmoothingRequest::joint_state(q, zero, zero);
      req.options.final_chunk = true;
      // Half feasible, half beyond the limits (up to 60 cm in 0.4 s).
      req.chunk = random_chunk(robot, q, rng, i % 2 == 0 ? 0.05 : 0.6);
      const SmoothingResult r = smoother.smooth(req);
      progress();
      if (!r.ok()) {
        ++refused;
        continue;
      }
      if (r.status == SmoothingStatus::kSlowedDown) ++slowed;
      if (r.status == SmoothingStatus::kSolved) ++solved;
      // An independent check with the validator: nothing accepted may violate a limit.
      if (!validate_trajectory(r.trajectory, robot.limits(), JointStart{q, zero, zero}).valid) ++accepted_violating;
    }
    std::cerr << "\n";
    nlohmann::json metrics;
    metrics["smooth_joint_chunk8_ms"] = stats(joint_ms);
    metrics["smooth_joint_chunk8_cold_ms"] = stats(cold_ms);
    metrics["smooth_joint_ipopt_iterations_count"] = stats(iterations);
    metrics["smooth_cartesian_chunk8_ms"] = stats(cart_ms);
    metrics["tracking_error_mm"] = stats(err_mm);
    metrics["tracking_error_deg"] = stats(err_deg);
    metrics["handoff_discontinuity"] = stats(handoff);
    metrics["validator_random_chunks_count"] = {{"value", a->validator_chunks},
                                                {"accepted_violating", accepted_violating},
                                                {"solved", solved},
                                                {"slowed_down", slowed},
                                                {"refused", refused}};
    const nlohmann::json out = {{"bench", "waypoints"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });

  struct ReachArgs {
    std::string out = "bench_reach.json", robot = "configs/robots/panda.yaml", planner = "RRTConnect";
    int scenes = 24;
    double budget_s = 1.0, voxel_m = 0.02;
    unsigned seed = 1;
  };
  auto r = std::make_shared<ReachArgs>();
  CLI::App* reach = bench->add_subcommand(
      "reach",
      "Collision-free reaching on seeded cluttered tabletop scenes (a wall of boxes between start and\n"
      "goal, loose boxes, a table). A scene counts as solvable when a plan exists within 10x the budget.\n"
      "Reports OMPL planning time, solved and collision-free counts (dense check without padding).");
  reach->add_option("--out", r->out, "Output JSON")->capture_default_str();
  reach->add_option("--robot", r->robot, "Robot config")->capture_default_str();
  reach->add_option("--scenes", r->scenes, "Number of scenes")->capture_default_str()->check(CLI::Range(1, 10000));
  reach->add_option("--budget", r->budget_s, "Planning budget per call, s")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  reach->add_option("--voxel", r->voxel_m, "Voxel edge, m")->capture_default_str()->check(CLI::PositiveNumber);
  reach->add_option("--planner", r->planner, "OMPL planner")->capture_default_str();
  reach->add_option("--seed", r->seed, "Random seed")->capture_default_str();
  reach->callback([r] {
    const RobotModel robot = RobotModel::load(r->robot);
    const Reacher reacher(robot, r->seed);
    std::vector<double> plan_ms, total_ms;
    long solvable = 0, solved = 0, collision_free = 0, direct = 0, planned = 0;
    nlohmann::json failures = nlohmann::json::array();
    for (int i = 0; i < r->scenes; ++i) {
      const TabletopScene scene = TabletopScene::random(robot, r->seed * 1000u + static_cast<unsigned>(i));
      const OccupancyMap map = OccupancyMap::from_points(scene.cloud_B, r->voxel_m);
      ReachRequest req;
      req.q_start = scene.q_start;
      req.X_BE_goal = scene.X_BE_goal;
      req.planner = r->planner;
      req.planning_budget_s = r->budget_s;
      ReachResult res = reacher.reach(req, map);
      const bool first_ok = res.ok();
      if (!first_ok && res.status == ReachStatus::kTimeout) {  // solvable at all?
        req.planning_budget_s = 10.0 * r->budget_s;
        res = reacher.reach(req, map);
      }
      std::cerr << "\rbench reach: " << i + 1 << "/" << r->scenes << std::flush;
      if (!res.ok() && res.status != ReachStatus::kSmoothingFailed) {
        failures.push_back({{"scene", i}, {"status", to_string(res.status)}, {"message", res.message}});
        continue;
      }
      ++solvable;
      if (!first_ok) {
        failures.push_back(
            {{"scene", i}, {"status", to_string(res.status)}, {"message", "needed the longer budget: " + res.message}});
        continue;
      }
      ++solved;
      direct += res.status == ReachStatus::kDirect ? 1 : 0;
      planned += res.status == ReachStatus::kPlanned ? 1 : 0;
      if (res.status == ReachStatus::kPlanned) plan_ms.push_back(res.plan_time_ms);
      total_ms.push_back(res.total_time_ms);
      const CollisionChecker exact(robot, map, 0.0);
      bool free = !res.trajectory.samples.empty();
      for (const auto& s : res.trajectory.samples) free = free && !exact.collides(s.q);
      collision_free += free ? 1 : 0;
    }
    std::cerr << "\n";
    nlohmann::json metrics;
    metrics["reach_plan_ms"] = stats(plan_ms);
    metrics["reach_total_ms"] = stats(total_ms);
    metrics["reach_scenes_count"] = {
        {"value", solvable}, {"scenes", r->scenes}, {"solved", solved},    {"collision_free", collision_free},
        {"direct", direct},  {"planned", planned},  {"failures", failures}};
    const nlohmann::json out = {{"bench", "reach"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(r->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
  add_sim_bench_verb(*bench);
  add_depth_bench_verb(*bench);
  add_bridge_bench_verb(*bench);
  add_roi_bench_verb(*bench);
#ifdef CAVLA_HAVE_CORE
  add_policy_bench_verb(*bench);
  add_pipeline_bench_verb(*bench);
#endif
}

}  // namespace cavla::cli
