// cavla replay --episode FILE [--demo I] --out DIR    ground-truth waypoints through the smoother
#include <algorithm>
#include <cavla_common/episode.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_waypoints/replay.hpp>
#include <cavla_waypoints/validator.hpp>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#ifdef CAVLA_HAVE_CORE
#include "learned_policy.hpp"
#endif
#include "plot.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {
namespace {

void write_plots(const std::string& dir, const ReplayResult& r, const RobotModel& robot) {
  const auto& ex = r.executed.samples;
  std::vector<double> t_ex, t_rec = r.recorded_time_s;
  for (const auto& s : ex) t_ex.push_back(s.t_s);
  auto axis = [](const std::vector<Eigen::Isometry3d>& poses, int a) {
    std::vector<double> v;
    for (const auto& X : poses) v.push_back(X.translation()(a));
    return v;
  };
  auto ex_axis = [&](int a) {
    std::vector<double> v;
    for (const auto& s : ex) v.push_back(s.X_BE.translation()(a));
    return v;
  };
  const char* names[3] = {"x", "y", "z"};
  std::vector<Chart> position;
  for (int a = 0; a < 3; ++a) {
    Chart c{std::string(names[a]) + " of the TCP", "t (s)", std::string(names[a]) + " (m)", {}, false};
    c.series.push_back({"ground truth", t_rec, axis(r.recorded, a), palette(7), false, true});
    c.series.push_back({"waypoints", t_rec, axis(r.waypoints, a), palette(1), true, false});
    c.series.push_back({"smoothed (1 kHz)", t_ex, ex_axis(a), palette(0), false, false});
    position.push_back(c);
  }
  write_charts_png(dir + "/positions.png", position, 1, 720, 260);

  std::vector<Chart> views;
  for (auto [a, b, title] : {std::tuple{0, 1, "top view (x-y)"}, std::tuple{0, 2, "side view (x-z)"}}) {
    Chart c{title, std::string(names[a]) + " (m)", std::string(names[b]) + " (m)", {}, true};
    c.series.push_back({"ground truth", axis(r.recorded, a), axis(r.recorded, b), palette(7), false, true});
    c.series.push_back({"waypoints", axis(r.waypoints, a), axis(r.waypoints, b), palette(1), true, false});
    c.series.push_back({"smoothed", ex_axis(a), ex_axis(b), palette(0), false, false});
    views.push_back(c);
  }
  write_charts_png(dir + "/paths.png", views, 2, 480, 420);

  if (!ex.empty() && ex.front().q.size() == robot.num_joints()) {
    const Limits& L = robot.limits();
    std::vector<Chart> joints;
    for (int kind = 0; kind < 2; ++kind) {
      Chart c{
          kind == 0 ? "joint velocity / limit" : "joint acceleration / limit", "t (s)", "fraction of limit", {}, false};
      for (int j = 0; j < robot.num_joints(); ++j) {
        std::vector<double> v;
        for (const auto& s : ex)
          v.push_back(kind == 0 ? s.dq(j) / L.velocity_rad_s(j) : s.ddq(j) / L.acceleration_rad_s2(j));
        c.series.push_back({"joint " + std::to_string(j + 1), t_ex, v, palette(static_cast<size_t>(j)), false, false});
      }
      const double t_end = t_ex.empty() ? 1.0 : t_ex.back();
      c.series.push_back({"limit", {0.0, t_end}, {1.0, 1.0}, cv::Scalar(0, 0, 200), false, true});
      c.series.push_back({"", {0.0, t_end}, {-1.0, -1.0}, cv::Scalar(0, 0, 200), false, true});
      joints.push_back(c);
    }
    write_charts_png(dir + "/joints.png", joints, 1, 720, 320);
  }
  Chart g{"gripper (0 open, 1 closed)", "t (s)", "command", {}, false};
  // The waypoints' gripper: the recording's, or with --policy the predicted ones (not ground truth).
  g.series.push_back({"waypoints", t_rec, r.recorded_gripper, palette(1), true, false});
  std::vector<double> ge;
  for (const auto& s : ex) ge.push_back(s.gripper);
  g.series.push_back({"smoothed", t_ex, ge, palette(0), false, false});
  write_charts_png(dir + "/gripper.png", {g}, 1, 720, 220);
}

}  // namespace

void add_replay_verbs(CLI::App& app) {
  struct Args {
    std::string episode, out, robot = "configs/robots/panda.yaml", mode = "joint", policy,
                              catalog = "configs/sim/objects.yaml", lexicon = "configs/lexicon.yaml";
    int demo = 0, chunk = 8;
  };
  auto a = std::make_shared<Args>();
  CLI::App* replay = app.add_subcommand(
      "replay",
      "Replay a demo's ground-truth waypoints through the smoother as a deployed policy would: a chunk\n"
      "of K waypoints every policy period, smoothed from the exact state at the hand-off. Compares\n"
      "the executed trajectory with the recorded poses (obs/ee_pos, obs/ee_ori). Writes DIR/metrics.json\n"
      "(ade_m, fde_m, rot_mean_deg, rot_max_deg, dtw_m, frechet_m, gripper_accuracy, duration_ratio),\n"
      "positions.png, paths.png, joints.png, gripper.png and report.md.");
  replay->add_option("--episode", a->episode, "HDF5 episode file")->required()->check(CLI::ExistingFile);
  replay->add_option("--demo", a->demo, "Demo index")->capture_default_str()->check(CLI::NonNegativeNumber);
  replay->add_option("--out", a->out, "Output directory")->required();
  replay->add_option("--robot", a->robot, "Robot config")->capture_default_str();
  replay->add_option("--mode", a->mode, "joint or cartesian")
      ->capture_default_str()
      ->check(CLI::IsMember({"joint", "cartesian"}));
  replay->add_option("--chunk", a->chunk, "Waypoints per chunk (K)")->capture_default_str()->check(CLI::Range(1, 64));
#ifdef CAVLA_HAVE_CORE
  replay
      ->add_option("--policy", a->policy,
                   "A checkpoint (directory or TorchScript export): replay its open-loop predictions (one per recorded "
                   "step) instead of the "
                   "ground-truth waypoints")
      ->check(CLI::ExistingPath);
  replay->add_option("--catalog", a->catalog, "Object catalog (with --policy: the ROI's detector)")
      ->capture_default_str();
  replay->add_option("--lexicon", a->lexicon, "Synonyms of types (with --policy)")->capture_default_str();
#endif
  replay->callback([a] {
    const EpisodeReader reader(a->episode);
    const Episode e = reader.read(static_cast<std::size_t>(a->demo));
    std::vector<Eigen::Isometry3d> truth;
    for (Eigen::Index t = 0; t < e.ee_pos.rows(); ++t) {
      truth.push_back(make_pose(e.ee_pos.row(t).transpose(),
                                quaternion_from_rotation_vector(e.ee_ori.row(t).transpose()),
                                a->episode + ": obs/ee_ori row " + std::to_string(t)));
    }
    const WaypointSmoother smoother(RobotModel::load(a->robot));
    ReplayOptions options;
    options.chunk_size = a->chunk;
    options.smoothing.mode = smoothing_mode_from_string(a->mode);
    RowMatrixXd waypoints = e.waypoints;
    nlohmann::json prediction;  // the policy's first waypoints against the recorded ones, before any smoothing
#ifdef CAVLA_HAVE_CORE
    if (!a->policy.empty()) {
      waypoints = predict_waypoints(a->policy, reader.info(), e, smoother.robot(), a->catalog, a->lexicon);
      double position = 0.0, worst = 0.0, gripper = 0.0;
      const Eigen::Index n = waypoints.rows() - 1;
      for (Eigen::Index t = 1; t <= n; ++t) {
        const double d = (waypoints.row(t).head<3>() - e.waypoints.row(t).head<3>()).norm();
        position += d;
        worst = std::max(worst, d);
        gripper += (waypoints(t, 7) >= 0.5) == (e.waypoints(t, 7) >= 0.5) ? 1.0 : 0.0;
      }
      prediction = {{"prediction_position_mean_m", n > 0 ? position / static_cast<double>(n) : 0.0},
                    {"prediction_position_max_m", worst},
                    {"prediction_gripper_accuracy", n > 0 ? gripper / static_cast<double>(n) : 0.0}};
    }
#endif
    const ReplayResult r = replay_waypoints(smoother, waypoints, options, &truth);
    fs::create_directories(a->out);
    const ValidationResult valid = validate_trajectory(r.executed, smoother.robot().limits());
    const ReplayMetrics& m = r.metrics;
    std::vector<double> ms = r.chunk_solve_ms;
    std::sort(ms.begin(), ms.end());
    nlohmann::json metrics = {{"episode", a->episode},
                              {"demo", e.name},
                              {"mode", a->mode},
                              {"source", a->policy.empty() ? std::string("ground_truth") : a->policy},
                              {"chunk_size", a->chunk},
                              {"ade_m", m.ade_m},
                              {"fde_m", m.fde_m},
                              {"rot_mean_deg", m.rot_mean_deg},
                              {"rot_max_deg", m.rot_max_deg},
                              {"dtw_m", m.dtw_m},
                              {"frechet_m", m.frechet_m},
                              {"gripper_accuracy", m.gripper_accuracy},
                              {"duration_ratio", m.duration_ratio},
                              {"steps", r.recorded.size()},
                              {"chunks", r.chunks},
                              {"slowed_down", r.slowed_down},
                              {"refused", r.refused},
                              {"refusal", r.refusal},
                              {"executed_samples", r.executed.samples.size()},
                              {"executed_valid", valid.valid},
                              {"validation", valid.message()},
                              {"chunk_solve_ms_p50", ms.empty() ? 0.0 : ms[ms.size() / 2]},
                              {"chunk_solve_ms_max", ms.empty() ? 0.0 : ms.back()}};
    if (prediction.is_object()) metrics.update(prediction);
    std::ofstream(a->out + "/metrics.json") << metrics.dump(2) << "\n";
    write_plots(a->out, r, smoother.robot());
    std::ofstream md(a->out + "/report.md");
    md << "# Replay of " << fs::path(a->episode).filename().string() << " / " << e.name << "\n\n"
       << "Ground-truth waypoints, " << r.recorded.size() << " steps at 20 Hz, replayed in " << r.chunks
       << " chunks of up to " << a->chunk << " through the " << a->mode << "-space smoother (closed-loop "
       << "replanning every 0.05 s), compared with the recorded poses.\n\n"
       << "| metric | value |\n| --- | --- |\n"
       << std::setprecision(4) << "| ADE | " << m.ade_m * 1e3 << " mm |\n| FDE | " << m.fde_m * 1e3 << " mm |\n"
       << "| rotation error mean / max | " << m.rot_mean_deg << " / " << m.rot_max_deg << " deg |\n"
       << "| DTW | " << m.dtw_m * 1e3 << " mm |\n| discrete Frechet | " << m.frechet_m * 1e3 << " mm |\n"
       << "| gripper accuracy | " << m.gripper_accuracy << " |\n| duration ratio | " << m.duration_ratio << " |\n"
       << "| chunks slowed down / refused | " << r.slowed_down << " / " << r.refused << " |\n"
       << "| executed trajectory | " << valid.message() << " |\n\n"
       << (r.refusal.empty() ? "" : "Refusal: " + r.refusal + "\n\n")
       << "![positions](positions.png)\n\n![paths](paths.png)\n\n"
       << (fs::exists(a->out + "/joints.png") ? "![joints](joints.png)\n\n" : "") << "![gripper](gripper.png)\n";
    std::cout << metrics.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
