// cavla depth cloud --episode FILE --demo I --step T --camera NAME --out FILE.pcd|.ply [--config YAML] [--raw]
#include <cavla_common/episode.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_depth/io.hpp>
#include <cavla_depth/processing.hpp>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli.hpp"
#include "recorded.hpp"

namespace cavla::cli {
namespace {

/// Top view (x forward up the image, y left) and side view (x right, z up) of a cloud, coloured
/// by height with the turbo map, so a user sees what the policy's depth branch sees.
cv::Mat cloud_picture(const PointCloud& cloud, const std::string& title) {
  const int S = 360, margin = 30;
  cv::Mat out(S + 2 * margin, 2 * S + 3 * margin, CV_8UC3, cv::Scalar(255, 255, 255));
  if (cloud.empty()) {
    cv::putText(out, title + ": no valid depth", cv::Point(margin, margin), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar(0, 0, 0), 1);
    return out;
  }
  const Eigen::Vector3f lo = cloud.xyz.rowwise().minCoeff(), hi = cloud.xyz.rowwise().maxCoeff();
  const float span = std::max({hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z(), 1e-3f});
  auto draw = [&](int panel, int a, int b, bool flip_a, const std::string& label) {
    const cv::Point origin(margin + panel * (S + margin), margin);
    cv::rectangle(out, origin, origin + cv::Point(S, S), cv::Scalar(210, 210, 210), 1);
    cv::putText(out, label, origin + cv::Point(4, -8), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
    // Draw low points first so that the tops of objects stay visible.
    std::vector<Eigen::Index> order(static_cast<std::size_t>(cloud.size()));
    for (Eigen::Index i = 0; i < cloud.size(); ++i) order[static_cast<std::size_t>(i)] = i;
    std::sort(order.begin(), order.end(), [&](auto i, auto j) { return cloud.xyz(2, i) < cloud.xyz(2, j); });
    for (Eigen::Index i : order) {
      const float ua = (cloud.xyz(a, i) - lo(a)) / span, ub = (cloud.xyz(b, i) - lo(b)) / span;
      const int px = static_cast<int>((flip_a ? 1.0f - ua : ua) * (S - 1)),
                py = static_cast<int>((1.0f - ub) * (S - 1));
      cv::Mat one(1, 1, CV_8UC1,
                  cv::Scalar(static_cast<int>(255 * (cloud.xyz(2, i) - lo.z()) / std::max(1e-3f, hi.z() - lo.z())))),
          c;
      cv::applyColorMap(one, c, cv::COLORMAP_TURBO);
      const cv::Vec3b col = c.at<cv::Vec3b>(0, 0);
      cv::circle(out, origin + cv::Point(px, py), 1, cv::Scalar(col[0], col[1], col[2]), cv::FILLED);
    }
  };
  draw(0, 1, 0, true, title + " top view (x up, y left)");
  draw(1, 0, 2, false, "side view (x right, z up), colour = height");
  char range[128];
  std::snprintf(range, sizeof range, "%ld points, z %.3f .. %.3f m, scale %.2f m per panel",
                static_cast<long>(cloud.size()), lo.z(), hi.z(), span);
  cv::putText(out, range, cv::Point(margin, S + margin + 20), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  return out;
}

}  // namespace

void add_depth_verbs(CLI::App& app) {
  CLI::App* depth = app.add_subcommand("depth", "Metric point clouds from recorded RGB-D");
  depth->require_subcommand(1);
  struct Args {
    std::string episode, camera = "agentview", out, config = "configs/depth/default.yaml";
    int demo = 0, step = 0;
    bool raw = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cloud = depth->add_subcommand(
      "cloud",
      "Back-project one recorded depth image with its camera's own model into the robot base frame,\n"
      "filter and sample it as the policy's depth branch does (--config), and write FILE.pcd or\n"
      "FILE.ply with colour, plus FILE.png (top and side views coloured by height). --raw writes every\n"
      "valid pixel instead. Prints JSON: pixel counts by reason, filter counts, points written.");
  cloud->add_option("--episode", a->episode, "HDF5 episode")->required()->check(CLI::ExistingFile);
  cloud->add_option("--demo", a->demo, "Demo index")->capture_default_str()->check(CLI::NonNegativeNumber);
  cloud->add_option("--step", a->step, "Step")->capture_default_str()->check(CLI::NonNegativeNumber);
  cloud->add_option("--camera", a->camera, "Camera name")->capture_default_str();
  cloud->add_option("--out", a->out, "Output .pcd or .ply")->required();
  cloud->add_option("--config", a->config, "Depth branch config")->capture_default_str();
  cloud->add_flag("--raw", a->raw, "Every valid pixel, no filtering or sampling");
  cloud->callback([a] {
    const std::string ext = std::filesystem::path(a->out).extension().string();
    if (ext != ".pcd" && ext != ".ply") throw InvalidArgument("--out must end in .pcd or .ply, got '" + a->out + "'");
    const Recorded recorded = Recorded::read(a->episode, a->demo);
    const CameraModel cam = recorded.camera_at(a->camera, a->step);
    const RgbdFrame frame = recorded.frame(a->camera, a->step);
    DepthConfig config = DepthConfig::load(a->config);
    config.colour = !frame.rgb.empty();
    BackprojectStats bp;
    FilterStats fs;
    BackProjector projector;
    PointCloud out = projector.backproject(frame, cam, CloudFrame::kBase, &bp, config.colour);
    nlohmann::json j = {{"episode", a->episode},   {"demo", a->demo},
                        {"step", a->step},         {"camera", a->camera},
                        {"pixels", bp.pixels},     {"valid", bp.valid},
                        {"zero", bp.zero},         {"not_finite", bp.not_finite},
                        {"negative", bp.negative}, {"out_of_range", bp.out_of_range}};
    if (!a->raw) {
      const PointCloud filtered = filter_cloud(out, config.filter, &fs);
      const SampledCloud s = sample_points(filtered, config.num_points, config.sampling, config.seed);
      out.xyz = s.xyz.leftCols(s.distinct_points);
      out.rgb = s.rgb.cols() ? Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic>(s.rgb.leftCols(s.distinct_points))
                             : Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic>();
      j["filter"] = {{"after_crop", fs.after_crop},
                     {"after_voxel", fs.after_voxel},
                     {"after_outliers", fs.after_outliers},
                     {"after_plane", fs.after_plane}};
      j["sampling"] = {{"method", to_string(config.sampling)},
                       {"num_points", config.num_points},
                       {"distinct_points", s.distinct_points},
                       {"has_depth", s.has_depth}};
    }
    const auto parent = std::filesystem::path(a->out).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent);
    write_cloud(a->out, out);
    const std::string png = std::filesystem::path(a->out).replace_extension(".png").string();
    cv::imwrite(png, cloud_picture(out, a->camera + " step " + std::to_string(a->step)));
    j["points_written"] = out.size();
    j["out"] = a->out;
    j["picture"] = png;
    std::cout << j.dump(2) << "\n";
  });
}

#ifndef CAVLA_HAVE_DEPTH_ENCODER
void add_depth_bench_verb(CLI::App& bench) {
  bench.add_subcommand("depth", "Unavailable: this cavla was built without the PointNet encoder")->callback([] {
    throw Error(
        "bench depth needs the PointNet encoder, and this cavla was built without it "
        "(CAVLA_DEPTH_ENCODER=OFF, as in sanitizer builds)");
  });
}
#endif

}  // namespace cavla::cli
