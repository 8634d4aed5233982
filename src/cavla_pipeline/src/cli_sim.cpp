// cavla sim render --bddl FILE [--cameras YAML] [--camera NAME] [--seed S] [--size N] --out DIR
#include <cavla_common/config.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_sim/errors.hpp>
#include <cavla_sim/renderer.hpp>
#include <cavla_sim/scene.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli.hpp"

namespace cavla::cli {

void add_sim_verbs(CLI::App& app) {
  CLI::App* sim =
      app.add_subcommand("sim", "The MuJoCo bench (scenes and cameras so far; the arm, expert and evaluation follow)");
  sim->require_subcommand(1);
  struct Args {
    std::string bddl, out, cameras = "configs/cameras/tabletop.yaml", catalog = "configs/sim/objects.yaml",
                           camera = "agentview";
    unsigned seed = 0;
    int size = 128;
  };
  auto a = std::make_shared<Args>();
  CLI::App* render = sim->add_subcommand(
      "render",
      "Build the scene of a BDDL task (objects placed from its :ranges with the seed), render one static\n"
      "camera headless, and write DIR/rgb.png, DIR/depth.png (turbo, near = red), DIR/segmentation.png,\n"
      "DIR/depth_m.tiff (float metres), DIR/scene.xml and DIR/render.json (backend, camera model,\n"
      "depth range, object placements).");
  render->add_option("--bddl", a->bddl, "BDDL task")->required()->check(CLI::ExistingFile);
  render->add_option("--out", a->out, "Output directory")->required();
  render->add_option("--cameras", a->cameras, "Camera config")->capture_default_str();
  render->add_option("--catalog", a->catalog, "Object catalog")->capture_default_str();
  render->add_option("--camera", a->camera, "Camera to render")->capture_default_str();
  render->add_option("--seed", a->seed, "Placement seed")->capture_default_str();
  render->add_option("--size", a->size, "Image width and height, px")
      ->capture_default_str()
      ->check(CLI::Range(8, 1024));
  render->callback([a] {
    const TaskSpec task = load_bddl(a->bddl);
    const Catalog catalog = Catalog::load(a->catalog);
    std::vector<CameraModel> cameras;
    for (const auto& c : load_cameras(a->cameras)) {
      if (!c.X_EC) cameras.push_back(c);  // wrist cameras need the arm, not loaded yet
    }
    const Scene scene = build_scene(task, catalog, cameras, a->seed);
    Renderer renderer(scene.mjcf, a->size, a->size);
    const RgbdFrame f = renderer.render(a->camera, a->size, a->size);
    const CameraModel cam = renderer.camera_model(a->camera, a->size, a->size);
    std::filesystem::create_directories(a->out);
    std::ofstream(a->out + "/scene.xml") << scene.mjcf;
    cv::Mat rgb(a->size, a->size, CV_8UC3, const_cast<std::uint8_t*>(f.rgb.data.data())), bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    cv::imwrite(a->out + "/rgb.png", bgr);
    cv::Mat depth(a->size, a->size, CV_32FC1, const_cast<float*>(f.depth.data.data()));
    cv::imwrite(a->out + "/depth_m.tiff", depth);
    double lo = 1e9, hi = 0.0;
    for (float z : f.depth.data) {
      if (z > 0.0f) lo = std::min(lo, static_cast<double>(z)), hi = std::max(hi, static_cast<double>(z));
    }
    cv::Mat gray(a->size, a->size, CV_8UC1), coloured;
    for (int i = 0; i < a->size * a->size; ++i) {
      const float z = f.depth.data[static_cast<size_t>(i)];
      gray.data[i] = z > 0.0f ? static_cast<uchar>(std::lround(255.0 * (1.0 - (z - lo) / std::max(1e-6, hi - lo)))) : 0;
    }
    cv::applyColorMap(gray, coloured, cv::COLORMAP_TURBO);
    cv::imwrite(a->out + "/depth.png", coloured);
    cv::Mat seg(a->size, a->size, CV_8UC3);
    for (int i = 0; i < a->size * a->size; ++i) {
      const int id = f.segmentation->data[static_cast<size_t>(i)];
      const auto k = static_cast<unsigned>(id + 1);
      seg.at<cv::Vec3b>(i / a->size, i % a->size) =
          id < 0 ? cv::Vec3b(0, 0, 0)
                 : cv::Vec3b(static_cast<uchar>(40 + (k * 97u) % 216), static_cast<uchar>(40 + (k * 57u) % 216),
                             static_cast<uchar>(40 + (k * 171u) % 216));
    }
    cv::imwrite(a->out + "/segmentation.png", seg);
    nlohmann::json objects = nlohmann::json::array();
    for (const auto& o : scene.objects) {
      const Eigen::Vector3d p = o.X_BO.translation();
      objects.push_back({{"name", o.name}, {"type", o.type}, {"xyz", {p.x(), p.y(), p.z()}}});
    }
    const nlohmann::json out = {{"backend", renderer.backend()},
                                {"camera",
                                 {{"name", cam.name},
                                  {"width", cam.width},
                                  {"height", cam.height},
                                  {"fx", cam.fx},
                                  {"fy", cam.fy},
                                  {"cx", cam.cx},
                                  {"cy", cam.cy}}},
                                {"depth_min_m", lo},
                                {"depth_max_m", hi},
                                {"objects", objects},
                                {"seed", a->seed}};
    std::ofstream(a->out + "/render.json") << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
