// cavla bench depth --out F.json     the depth branch (back-project, crop, voxel, sample, encode) of
//                                    two cameras against every valid pixel through the same encoder
#include <cavla_common/task.hpp>
#include <cavla_depth/depth_encoder.hpp>
#include <cavla_depth/processing.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "progress.hpp"

namespace cavla::cli {
namespace {

using clock_type = std::chrono::steady_clock;
double ms_since(clock_type::time_point t0) {
  return std::chrono::duration<double, std::milli>(clock_type::now() - t0).count();
}

/// One policy step's input: every camera's frame and model, rendered from a bench scene.
struct Views {
  std::vector<RgbdFrame> frames;
  std::vector<CameraModel> cameras;
};

}  // namespace

void add_depth_bench_verb(CLI::App& bench) {
  struct Args {
    std::string out = "bench_depth.json", suite = "configs/suites/tabletop10.yaml",
                config = "configs/depth/default.yaml";
    int scenes = 8, repeats = 25, all_pixels_repeats = 2, threads = 2;
  };
  auto a = std::make_shared<Args>();
  CLI::App* depth = bench.add_subcommand(
      "depth",
      "Time the policy's depth branch for the bench's two cameras, per step: back-projection with\n"
      "each camera's model, the config's filters (crop box, voxel grid, ...), sampling to N points and\n"
      "the PointNet encoder (one per camera), at 128x128 (depth_branch_2cam_128_ms) and 224x224\n"
      "(depth_branch_2cam_224_ms). In the same run, every valid pixel goes through the same encoder\n"
      "without crop or sampling (all_pixels_2cam_128_ms), and speedup_vs_all_pixels_x is the ratio\n"
      "of the medians. Frames are rendered from the first --scenes tasks of the suite.");
  depth->add_option("--out", a->out, "Output JSON")->capture_default_str();
  depth->add_option("--suite", a->suite, "Suite whose scenes are rendered")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  depth->add_option("--config", a->config, "Depth branch config")->capture_default_str()->check(CLI::ExistingFile);
  depth->add_option("--scenes", a->scenes, "Scenes (one per task, in suite order)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  depth->add_option("--repeats", a->repeats, "Passes over the scenes for the branch timings")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  depth->add_option("--all-pixels-repeats", a->all_pixels_repeats, "Passes over the scenes for the all-pixels timing")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  depth->add_option("--threads", a->threads, "libtorch intra-op threads")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  depth->callback([a] {
    const Suite suite = Suite::load(a->suite);
    const BenchSetup setup = BenchSetup::load(suite);
    const DepthConfig config = DepthConfig::load(a->config);
    DepthEncoder::set_threads(a->threads);
    std::vector<std::string> names;
    for (const CameraModel& c : setup.cameras) names.push_back(c.name);
    DepthEncoder encoder(names, PointNetOptions{}, 0);

    // Render every scene once per resolution, with each camera's own model at that size.
    const std::vector<int> sizes = {128, 224};
    std::map<int, std::vector<Views>> views;
    const int scenes = std::min<int>(a->scenes, static_cast<int>(suite.tasks.size()));
    {
      ProgressBar bar("bench depth: render", scenes);
      for (int s = 0; s < scenes; ++s) {
        const TaskSpec task = load_bddl(suite.tasks[static_cast<std::size_t>(s)].bddl_path);
        auto simulation = make_simulation(setup, task, static_cast<std::uint64_t>(s), true);
        for (int size : sizes) {
          Views v;
          for (const CameraModel& c : setup.cameras) {
            v.frames.push_back(simulation->render(c.name, size, size));
            v.cameras.push_back(simulation->camera_model(c.name, size, size));
          }
          views[size].push_back(std::move(v));
        }
        bar.update(s + 1, suite.tasks[static_cast<std::size_t>(s)].id);
      }
      bar.finish();
    }

    nlohmann::json metrics;
    std::map<int, double> branch_p50;
    for (int size : sizes) {
      DepthBranch branch(config);
      std::vector<double> total, backproject, filter, sample, encode, valid, filtered;
      const int n = a->repeats * scenes;
      ProgressBar bar("bench depth: branch " + std::to_string(size) + "x" + std::to_string(size), n);
      for (int r = -1; r < a->repeats; ++r) {  // r = -1 warms up (ray tables, allocator)
        for (const Views& v : views[size]) {
          std::vector<SampledCloud> clouds;
          BranchTimes step;
          double valid_points = 0.0, filtered_points = 0.0;
          const auto t0 = clock_type::now();
          for (std::size_t c = 0; c < v.frames.size(); ++c) {
            BackprojectStats bp;
            FilterStats fs;
            BranchTimes t;
            clouds.push_back(branch.process(v.frames[c], v.cameras[c], &bp, &fs, &t));
            step.backproject_ms += t.backproject_ms;
            step.filter_ms += t.filter_ms;
            step.sample_ms += t.sample_ms;
            valid_points += static_cast<double>(bp.valid);
            filtered_points += static_cast<double>(fs.after_plane);
          }
          const auto e0 = clock_type::now();
          const Eigen::MatrixXf tokens = encoder.encode(clouds);
          const double encode_ms = ms_since(e0), total_ms = ms_since(t0);
          if (!tokens.allFinite()) throw Error("bench depth: the encoder returned a non-finite token");
          if (r < 0) continue;
          total.push_back(total_ms);
          backproject.push_back(step.backproject_ms);
          filter.push_back(step.filter_ms);
          sample.push_back(step.sample_ms);
          encode.push_back(encode_ms);
          valid.push_back(valid_points);
          filtered.push_back(filtered_points);
          bar.update(static_cast<int>(total.size()));
        }
      }
      bar.finish();
      nlohmann::json m = stats(total);
      m["stages_p50_ms"] = {{"backproject", stats(backproject)["p50"]},
                            {"filter", stats(filter)["p50"]},
                            {"sample", stats(sample)["p50"]},
                            {"encode", stats(encode)["p50"]}};
      m["valid_pixels_2cam_mean"] = stats(valid)["mean"];
      m["filtered_points_2cam_mean"] = stats(filtered)["mean"];
      m["num_points"] = config.num_points;
      m["sampling"] = to_string(config.sampling);
      m["encode_ms"] = stats(encode);
      metrics["depth_branch_2cam_" + std::to_string(size) + "_ms"] = m;
      branch_p50[size] = m["p50"].get<double>();
    }

    {  // The authors' approach: every valid pixel, no crop, no sampling, the same encoders.
      BackProjector projector;
      std::vector<double> total, points;
      ProgressBar bar("bench depth: all pixels 128x128", a->all_pixels_repeats * scenes);
      for (int r = 0; r < a->all_pixels_repeats; ++r) {
        for (const Views& v : views[128]) {
          double n = 0.0;
          const auto t0 = clock_type::now();
          for (std::size_t c = 0; c < v.frames.size(); ++c) {
            const PointCloud cloud = projector.backproject(v.frames[c], v.cameras[c], CloudFrame::kBase);
            n += static_cast<double>(cloud.size());
            if (!cloud.empty()) encoder.encode_points(c, cloud.xyz);
          }
          total.push_back(ms_since(t0));
          points.push_back(n);
          bar.update(static_cast<int>(total.size()));
        }
      }
      bar.finish();
      nlohmann::json m = stats(total);
      m["points_2cam_mean"] = stats(points)["mean"];
      metrics["all_pixels_2cam_128_ms"] = m;
      metrics["speedup_vs_all_pixels_x"] = {{"value", m["p50"].get<double>() / branch_p50[128]},
                                            {"of", "all_pixels_2cam_128_ms.p50 / depth_branch_2cam_128_ms.p50"}};
    }
    metrics["encoder_params_count"] = {{"value", encoder.parameter_count(false)},
                                       {"with_projection", encoder.parameter_count(true)},
                                       {"encoders", names.size()}};
    nlohmann::json machine = machine_json();
    machine["torch_threads"] = a->threads;
    const nlohmann::json out = {{"bench", "depth"},    {"machine", machine}, {"suite", a->suite},
                                {"config", a->config}, {"scenes", scenes},   {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
