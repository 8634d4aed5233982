// cavla episode info FILE.hdf5                        demos, lengths, keys, cameras, instruction (JSON)
// cavla episode frame FILE.hdf5 --demo I --step T --out F.png   RGB | depth | segmentation per camera
#include <cavla_common/episode.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_common/json.hpp>
#include <cmath>
#include <iostream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli.hpp"

namespace cavla::cli {
namespace {

nlohmann::json info_json(const EpisodeReader& r) {
  const EpisodeFileInfo& info = r.info();
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& c : info.cameras) cameras.push_back(to_json(c));
  nlohmann::json demos = nlohmann::json::array();
  for (const auto& name : r.demo_names()) {
    nlohmann::json keys = nlohmann::json::array();
    bool has_waypoints = false;
    for (const auto& k : r.keys(name)) {
      keys.push_back({{"key", k.key}, {"shape", k.shape}, {"dtype", k.dtype}});
      has_waypoints = has_waypoints || k.key == "waypoints";
    }
    demos.push_back(
        {{"name", name},
         {"length", r.length(name)},
         {"waypoints", has_waypoints ? "stored" : "derived from obs/ee_pos, obs/ee_ori, obs/gripper_states"},
         {"keys", keys}});
  }
  return {{"file", r.path()},
          {"env_name", info.env_name},
          {"instruction", info.instruction},
          {"cot", info.cot},
          {"task_id", info.task_id},
          {"bddl_file_name", info.bddl_file_name},
          {"num_demos", r.num_demos()},
          {"num_demos_attribute", info.num_demos},
          {"total_steps",
           [&] {
             long long n = 0;
             for (const auto& name : r.demo_names()) n += r.length(name);
             return n;
           }()},
          {"cameras", cameras},
          {"demos", demos}};
}

// Nearest-neighbour upscale so that small frames stay crisp in the picture.
cv::Mat enlarge(const cv::Mat& m, int scale) {
  cv::Mat out;
  cv::resize(m, out, cv::Size(), scale, scale, cv::INTER_NEAREST);
  return out;
}

cv::Mat colour_depth(const float* d, int h, int w, float lo, float hi) {
  cv::Mat gray(h, w, CV_8UC1), out;
  for (int i = 0; i < h * w; ++i) {
    const float z = d[i];
    const bool valid = std::isfinite(z) && z > 0.0f;
    gray.data[i] = valid ? static_cast<uchar>(std::lround(255.0 * (1.0 - (z - lo) / std::max(1e-6f, hi - lo)))) : 0;
  }
  cv::applyColorMap(gray, out, cv::COLORMAP_TURBO);
  for (int i = 0; i < h * w; ++i) {
    if (!(std::isfinite(d[i]) && d[i] > 0.0f)) out.at<cv::Vec3b>(i / w, i % w) = cv::Vec3b(0, 0, 0);
  }
  return out;
}

cv::Mat colour_segmentation(const std::int32_t* s, int h, int w) {
  cv::Mat out(h, w, CV_8UC3);
  for (int i = 0; i < h * w; ++i) {
    // A fixed hash of the id gives each object a stable, distinct colour; -1 (nothing) is black.
    const auto id = static_cast<std::uint32_t>(s[i]);
    out.at<cv::Vec3b>(i / w, i % w) =
        s[i] < 0 ? cv::Vec3b(0, 0, 0)
                 : cv::Vec3b(static_cast<uchar>(60 + (id * 97u) % 196), static_cast<uchar>(60 + (id * 57u) % 196),
                             static_cast<uchar>(60 + (id * 171u) % 196));
  }
  return out;
}

}  // namespace

void add_episode_verbs(CLI::App& app) {
  CLI::App* episode =
      app.add_subcommand("episode", "Inspect HDF5 episode files (LIBERO layout plus depth and waypoints)");
  episode->require_subcommand(1);

  auto file = std::make_shared<std::string>();
  CLI::App* info = episode->add_subcommand(
      "info",
      "Print the demos (name, length, every key with shape and dtype, whether waypoints are stored\n"
      "or derived), the cameras (intrinsics and poses) and the instruction as JSON.");
  info->add_option("file", *file, "HDF5 episode file")->required()->check(CLI::ExistingFile);
  info->callback([file] {
    const EpisodeReader r(*file);
    std::cout << info_json(r).dump(2) << "\n";
  });

  struct FrameArgs {
    std::string file, out;
    int demo = 0, step = 0, scale = 4;
  };
  auto a = std::make_shared<FrameArgs>();
  CLI::App* frame =
      episode->add_subcommand("frame",
                              "Write one step of a demo as a PNG: a row per camera with RGB, depth (turbo colour map,\n"
                              "near = red, invalid = black) and segmentation. Prints depth statistics as JSON.");
  frame->add_option("file", a->file, "HDF5 episode file")->required()->check(CLI::ExistingFile);
  frame->add_option("--demo", a->demo, "Demo index")->capture_default_str()->check(CLI::NonNegativeNumber);
  frame->add_option("--step", a->step, "Step index within the demo")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  frame->add_option("--scale", a->scale, "Upscale factor of the picture")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));
  frame->add_option("--out", a->out, "Output PNG file")->required();
  frame->callback([a] {
    const EpisodeReader r(a->file);
    const Episode e = r.read(static_cast<std::size_t>(a->demo));
    if (a->step >= e.length()) {
      throw InvalidArgument("--step " + std::to_string(a->step) + " is out of range: demo '" + e.name + "' has " +
                            std::to_string(e.length()) + " steps");
    }
    if (e.rgb.empty()) throw InvalidArgument(a->file + ": demo '" + e.name + "' has no camera images");
    std::vector<cv::Mat> rows;
    nlohmann::json stats = nlohmann::json::object();
    const auto t = static_cast<size_t>(a->step);
    for (const auto& [camera, rgb] : e.rgb) {
      const int h = static_cast<int>(rgb.shape[1]), w = static_cast<int>(rgb.shape[2]);
      cv::Mat colour(h, w, CV_8UC3, const_cast<std::uint8_t*>(rgb.data.data() + t * h * w * 3));
      cv::Mat bgr;
      cv::cvtColor(colour, bgr, cv::COLOR_RGB2BGR);
      std::vector<cv::Mat> tiles = {bgr};
      if (auto d = e.depth.find(camera); d != e.depth.end()) {
        const float* frame_depth = d->second.data.data() + t * h * w;
        float lo = std::numeric_limits<float>::max(), hi = 0.0f;
        size_t valid = 0;
        for (int i = 0; i < h * w; ++i) {
          if (std::isfinite(frame_depth[i]) && frame_depth[i] > 0.0f) {
            lo = std::min(lo, frame_depth[i]);
            hi = std::max(hi, frame_depth[i]);
            ++valid;
          }
        }
        tiles.push_back(colour_depth(frame_depth, h, w, lo, hi));
        stats[camera] = {{"depth_min_m", valid ? lo : 0.0f},
                         {"depth_max_m", hi},
                         {"valid_fraction", static_cast<double>(valid) / (h * w)}};
      }
      if (auto s = e.segmentation.find(camera); s != e.segmentation.end()) {
        tiles.push_back(colour_segmentation(s->second.data.data() + t * h * w, h, w));
      }
      cv::Mat row;
      cv::hconcat(tiles, row);
      rows.push_back(enlarge(row, a->scale));
    }
    // Rows of different widths (a camera without depth) are padded to the widest.
    int width = 0;
    for (const auto& row : rows) width = std::max(width, row.cols);
    for (auto& row : rows) cv::copyMakeBorder(row, row, 0, 0, 0, width - row.cols, cv::BORDER_CONSTANT);
    cv::Mat sheet;
    cv::vconcat(rows, sheet);
    if (!cv::imwrite(a->out, sheet)) throw Error("cannot write '" + a->out + "'");
    std::cout << nlohmann::json{{"out", a->out}, {"demo", e.name}, {"step", a->step}, {"cameras", stats}}.dump(2)
              << "\n";
  });
}

}  // namespace cavla::cli
