// cavla roi entities --bddl FILE | --instruction TEXT [--vocabulary a,b,c]     JSON entities
// cavla roi show --episode F --demo I --out DIR                                 ROI overlays and a strip
// cavla bench roi --out F.json                                                  extraction and tracking time
#include <cavla_common/config.hpp>
#include <cavla_common/task.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/entities.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/expert.hpp>
#include <cavla_sim/rollout.hpp>
#include <cavla_sim/suite.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "cli.hpp"
#include "plot.hpp"
#include "progress.hpp"
#include "recorded.hpp"
#include "task_roi.hpp"

namespace cavla::cli {
namespace {

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

/// One frame of a tracked sequence: the arm's configuration when known, and the ground truth
/// when recorded.
struct SequenceFrame {
  RgbdFrame frame;
  CameraModel camera;
  std::optional<Eigen::VectorXd> q;
};

/// What tracking a sequence gave at each step.
struct TrackedStep {
  Detections detections;
  RoiMask roi;
  double update_ms = 0.0;                           ///< the detector's time at step 0, the tracker's after
  std::map<std::string, double> iou;                ///< against the segmentation, when the truth is known
  std::map<std::string, std::size_t> truth_pixels;  ///< what the segmentation sees of each
  /// Each entity's top-face centre (what the policy reads as its position), base frame, m.
  std::vector<std::optional<Eigen::Vector3f>> positions_B;
  /// Distance of that position from the one of the segmentation mask's, m, when the truth is known.
  std::map<std::string, double> position_error_m;
  std::vector<std::string> held;  ///< the entities read from their last clear view (TaskRoi::Step::held)
};

/// Where the scene put each entity (its top face's centre, what mask_top_centre_B estimates),
/// base frame, m: true until the arm moves it.
using ScenePositions = std::map<std::string, Eigen::Vector3d>;

/// Detects `names` in the first frame with the point-cloud detector, then tracks them; each
/// step's ROI is the union of the tracked masks and the gripper's (from kinematics, when q is
/// known). `truth_names`, when given, are the segmentation ids' names for the IoU. `hold_hidden`:
/// every object is read from its last clear view while something in front hides it
/// (TaskRoi::set_hold_hidden).
std::vector<TrackedStep> track_sequence(const std::vector<SequenceFrame>& frames, const std::vector<std::string>& names,
                                        const std::map<std::string, std::string>& types,
                                        const AppearanceCatalog& catalog, const RobotModel& robot,
                                        const RoiOptions& roi_options, const std::vector<std::string>* truth_names,
                                        ProgressBar* progress, bool hold_hidden = false) {
  std::vector<TrackedStep> out;
  TaskRoi task_roi(catalog, robot, names, types, roi_options);
  task_roi.set_hold_hidden(hold_hidden);
  for (std::size_t t = 0; t < frames.size(); ++t) {
    const SequenceFrame& f = frames[t];
    TrackedStep step;
    TaskRoi::Step s = task_roi.step(f.frame, f.camera, f.q);
    step.update_ms = s.track_ms;
    step.detections = std::move(s.detections);
    step.roi = std::move(s.roi);
    step.positions_B = std::move(s.entity_positions_B);
    step.held = std::move(s.held);
    if (truth_names != nullptr && f.frame.segmentation) {
      const Detections truth = SegmentationDetector(*truth_names).detect(f.frame, f.camera, names);
      const auto truth_B = entity_positions_B(truth, names, f.frame.depth, f.camera);
      for (std::size_t i = 0; i < names.size(); ++i) {
        if (truth_B[i] && step.positions_B[i])
          step.position_error_m[names[i]] = (*truth_B[i] - *step.positions_B[i]).norm();
      }
      for (const Detection& d : truth.found) {
        const auto it = std::find_if(step.detections.found.begin(), step.detections.found.end(),
                                     [&](const Detection& x) { return x.instance == d.instance; });
        step.iou[d.instance] = it == step.detections.found.end() ? 0.0 : iou(it->mask, d.mask);
        step.truth_pixels[d.instance] = d.pixels;
      }
    }
    out.push_back(std::move(step));
    if (progress != nullptr) progress->update(static_cast<int>(t + 1));
  }
  return out;
}

/// The RGB at `scale` with the ROI: outside darkened, each entity's outline in its colour, the
/// patch grid with each cell's weight, and a caption.
cv::Mat overlay(const SequenceFrame& f, const TrackedStep& s, const std::vector<std::string>& names, int scale,
                const std::string& caption) {
  cv::Mat img;
  cv::resize(bgr_of(f.frame), img, cv::Size(), scale, scale, cv::INTER_NEAREST);
  cv::Mat roi(s.roi.mask.height, s.roi.mask.width, CV_8UC1, const_cast<std::uint8_t*>(s.roi.mask.data.data())), big;
  cv::resize(roi, big, img.size(), 0, 0, cv::INTER_NEAREST);
  cv::Mat dark = img * 0.35;
  dark.copyTo(img, big == 0);
  // The patch grid: each cell's weight as a number (what Pool(v, M) reads).
  const int rows = static_cast<int>(s.roi.patch_weights.rows()), cols = static_cast<int>(s.roi.patch_weights.cols());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const cv::Rect cell(c * img.cols / cols, r * img.rows / rows, img.cols / cols, img.rows / rows);
      cv::rectangle(img, cell, cv::Scalar(90, 90, 90), 1);
      const float w = s.roi.patch_weights(r, c);
      if (w >= 0.05f) {
        cv::putText(img, cv::format("%.1f", w), cell.tl() + cv::Point(3, 12), cv::FONT_HERSHEY_PLAIN, 0.8,
                    cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
      }
    }
  }
  for (const Detection& d : s.detections.found) {
    const std::size_t k = static_cast<std::size_t>(std::find(names.begin(), names.end(), d.instance) - names.begin());
    cv::Mat m(d.mask.height, d.mask.width, CV_8UC1, const_cast<std::uint8_t*>(d.mask.data.data())), mb;
    cv::resize(m, mb, img.size(), 0, 0, cv::INTER_NEAREST);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mb, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(img, contours, -1, palette(k), 2, cv::LINE_AA);
  }
  // Legend and caption on a band below.
  cv::Mat band(22 + 16 * static_cast<int>(names.size()), img.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(band, caption, cv::Point(4, 15), cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  for (std::size_t k = 0; k < names.size(); ++k) {
    const bool seen = std::any_of(s.detections.found.begin(), s.detections.found.end(),
                                  [&](const Detection& d) { return d.instance == names[k]; });
    std::string label = names[k] + (seen ? "" : " (not seen)");
    if (s.iou.count(names[k])) label += cv::format("  IoU %.2f", s.iou.at(names[k]));
    const int y = 32 + 16 * static_cast<int>(k);
    cv::rectangle(band, cv::Rect(6, y - 9, 10, 10), palette(k), cv::FILLED);
    cv::putText(band, label, cv::Point(22, y), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::Mat out;
  cv::vconcat(img, band, out);
  return out;
}

void write_png(const std::string& path, const cv::Mat& img) {
  if (!cv::imwrite(path, img)) throw Error("cannot write '" + path + "'");
}

}  // namespace

void add_roi_verbs(CLI::App& app) {
  CLI::App* roi = app.add_subcommand("roi", "Task-aware regions of interest: what an instruction is about");
  roi->require_subcommand(1);
  struct Args {
    std::string bddl, instruction, vocabulary, lexicon = "configs/lexicon.yaml";
  };
  auto a = std::make_shared<Args>();
  CLI::App* entities = roi->add_subcommand(
      "entities",
      "The objects and locations an instruction names, as JSON: {objects, locations, warnings}, each\n"
      "entity with its name (the scene instance), type, text and character span. With --bddl, the task's instruction "
      "and\n"
      "its objects and fixtures (with their initial positions, for 'left', 'back', ...); with\n"
      "--instruction, the --vocabulary names, or noun phrases when none is given.");
  auto* bddl = entities->add_option("--bddl", a->bddl, "BDDL task file")->check(CLI::ExistingFile);
  auto* text = entities->add_option("--instruction", a->instruction, "An instruction");
  bddl->excludes(text);
  entities->add_option("--vocabulary", a->vocabulary, "Comma-separated scene names (with --instruction)")->needs(text);
  entities->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  entities->callback([a] {
    if (a->bddl.empty() && a->instruction.empty()) throw InvalidArgument("give --bddl FILE or --instruction TEXT");
    const EntityExtractor extractor(Lexicon::load(a->lexicon));
    std::string instruction = a->instruction;
    Vocabulary vocabulary = Vocabulary::from_names(split_commas(a->vocabulary));
    if (!a->bddl.empty()) {
      const TaskSpec task = load_bddl(a->bddl);
      instruction = task.language;
      vocabulary = Vocabulary::from_task(task);
    }
    nlohmann::json j = extractor.extract(instruction, vocabulary).to_json();
    j["instruction"] = instruction;
    std::cout << j.dump(2) << "\n";
  });

  struct ShowArgs {
    std::string episode, out, camera = "agentview", robot = "configs/robots/panda.yaml",
                              catalog = "configs/sim/objects.yaml", lexicon = "configs/lexicon.yaml";
    int demo = 0, pictures = 4, strip = 10, scale = 4, dilation = 4, grid = 8;
    bool hold_hidden = false;
  };
  auto sa = std::make_shared<ShowArgs>();
  CLI::App* show = roi->add_subcommand(
      "show",
      "The task-aware ROI through a recorded episode, as pictures. The instruction's entities (from the\n"
      "file's BDDL) are detected in the first frame by the point-cloud detector and tracked through\n"
      "every step; the ROI is their union with the gripper's mask from the recorded joints, dilated.\n"
      "Writes DIR/step_<t>.png (RGB with the ROI lit, each entity outlined, the patch grid with its\n"
      "weights), DIR/strip.png (steps across the episode) and DIR/roi.json (per step: found, missing,\n"
      "coverage, tracking time, each entity's 3-D position as the policy reads it (the centre of its\n"
      "top face), the IoU and position error against the recorded segmentation when there is one,\n"
      "and, until the gripper first closes, the position's error against the scene rebuilt from the\n"
      "episode's seed: horizontal distance from the object's axis, height above its top; with\n"
      "--hold-hidden, the entities read from their last clear view).");
  show->add_option("--episode", sa->episode, "HDF5 episode recorded by `cavla sim generate`")
      ->required()
      ->check(CLI::ExistingFile);
  show->add_option("--demo", sa->demo, "Demo index")->capture_default_str()->check(CLI::NonNegativeNumber);
  show->add_option("--out", sa->out, "Output directory")->required();
  show->add_option("--camera", sa->camera, "Camera")->capture_default_str();
  show->add_option("--pictures", sa->pictures, "Overlay pictures, evenly spaced")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  show->add_option("--strip", sa->strip, "Frames in the strip")->capture_default_str()->check(CLI::Range(2, 40));
  show->add_option("--scale", sa->scale, "Upscaling of the pictures")->capture_default_str()->check(CLI::Range(1, 8));
  show->add_option("--dilation", sa->dilation, "ROI dilation, pixels")->capture_default_str()->check(CLI::Range(0, 64));
  show->add_option("--grid", sa->grid, "Patch grid (rows = columns)")->capture_default_str()->check(CLI::Range(1, 64));
  show->add_option("--robot", sa->robot, "Robot config")->capture_default_str()->check(CLI::ExistingFile);
  show->add_option("--catalog", sa->catalog, "Object catalog (appearance prototypes)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  show->add_option("--lexicon", sa->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  show->add_flag("--hold-hidden", sa->hold_hidden,
                 "Read each object from its last clear view while something in front (the hand) hides it, "
                 "as a checkpoint with model.hold_hidden_entities does");
  show->callback([sa] {
    const Recorded rec = Recorded::read(sa->episode, sa->demo);
    const int steps = rec.episode.length();
    rec.camera_at(sa->camera, 0);  // an unknown camera fails here, naming the file's cameras
    if (rec.info.bddl_file_content.empty()) throw InvalidArgument(sa->episode + ": no BDDL task in the file");
    const TaskSpec task = parse_bddl(rec.info.bddl_file_content, rec.info.bddl_file_name);
    const Entities entities =
        EntityExtractor(Lexicon::load(sa->lexicon)).extract(task.language, Vocabulary::from_task(task));
    const std::vector<std::string> names = entity_instances(entities, task);
    const RobotModel robot = RobotModel::load(sa->robot);
    const bool have_q =
        rec.episode.joint_states.rows() == steps && rec.episode.joint_states.cols() == robot.num_joints();
    std::vector<SequenceFrame> frames;
    for (int t = 0; t < steps; ++t) {
      SequenceFrame f{rec.frame(sa->camera, t), rec.camera_at(sa->camera, t), std::nullopt};
      if (have_q) f.q = rec.episode.joint_states.row(t).transpose();
      frames.push_back(std::move(f));
    }
    // The segmentation ids name the bodies of the scene the episode was recorded in: rebuilt from its seed.
    std::optional<std::vector<std::string>> truth_names;
    ScenePositions scene_B;
    if (rec.episode.seed) {
      const BenchSetup setup{robot, Catalog::load(sa->catalog), rec.info.cameras};
      const auto sim = make_simulation(setup, task, *rec.episode.seed, true);
      if (frames.front().frame.segmentation) truth_names = sim->segment_names();
      for (const PlacedObject& o : sim->scene().objects) {
        scene_B[o.name] = sim->object_pose(o.name).translation() + Eigen::Vector3d(0.0, 0.0, o.size_m.z());
      }
    }
    // The scene's positions hold until the gripper first closes (the recorded command).
    int untouched_steps = scene_B.empty() ? 0 : steps;
    for (int t = 0; t < untouched_steps; ++t) {
      if (rec.episode.waypoints.rows() == steps && rec.episode.waypoints(t, 7) >= 0.5) untouched_steps = t;
    }
    RoiOptions roi_options;
    roi_options.dilation_px = sa->dilation;
    roi_options.grid_rows = roi_options.grid_cols = sa->grid;
    ProgressBar bar("roi show", steps);
    const std::vector<TrackedStep> tracked =
        track_sequence(frames, names, instance_types(task), AppearanceCatalog::load(sa->catalog), robot, roi_options,
                       truth_names ? &*truth_names : nullptr, &bar, sa->hold_hidden);
    bar.finish();

    std::filesystem::create_directories(sa->out);
    auto spaced = [&](int n) {
      std::vector<int> at;
      for (int k = 0; k < n; ++k)
        at.push_back(n == 1 ? 0 : static_cast<int>(std::lround(k * (steps - 1.0) / (n - 1.0))));
      at.erase(std::unique(at.begin(), at.end()), at.end());
      return at;
    };
    nlohmann::json pictures = nlohmann::json::array();
    for (const int t : spaced(sa->pictures)) {
      const std::string path = (std::filesystem::path(sa->out) / cv::format("step_%04d.png", t)).string();
      write_png(path,
                overlay(frames[static_cast<std::size_t>(t)], tracked[static_cast<std::size_t>(t)], names, sa->scale,
                        cv::format("%s  step %d/%d  ROI %.0f%%", sa->camera.c_str(), t, steps - 1,
                                   100.0 * tracked[static_cast<std::size_t>(t)].roi.fraction)));
      pictures.push_back(path);
    }
    std::vector<cv::Mat> tiles;
    for (const int t : spaced(sa->strip)) {
      tiles.push_back(overlay(frames[static_cast<std::size_t>(t)], tracked[static_cast<std::size_t>(t)], names, 2,
                              cv::format("step %d", t)));
    }
    cv::Mat strip;
    cv::hconcat(tiles, strip);
    const std::string strip_path = (std::filesystem::path(sa->out) / "strip.png").string();
    write_png(strip_path, strip);

    nlohmann::json per_step = nlohmann::json::array();
    std::vector<double> track_ms;
    std::map<std::string, double> worst;
    std::map<std::string, std::vector<double>> errors;                   // cm
    std::map<std::string, std::vector<double>> axis_errors, top_errors;  // cm, against the scene
    for (int t = 0; t < steps; ++t) {
      const TrackedStep& s = tracked[static_cast<std::size_t>(t)];
      nlohmann::json found = nlohmann::json::array();
      for (const Detection& d : s.detections.found) found.push_back({{"name", d.instance}, {"pixels", d.pixels}});
      nlohmann::json j = {{"step", t},
                          {"found", found},
                          {"missing", s.detections.missing},
                          {"coverage", to_string(s.roi.coverage)},
                          {"roi_fraction", s.roi.fraction},
                          {"update_ms", s.update_ms}};
      if (!s.iou.empty()) j["iou"] = s.iou;
      if (!s.held.empty()) j["held"] = s.held;
      nlohmann::json positions = nlohmann::json::object();
      for (std::size_t i = 0; i < names.size(); ++i) {
        const auto& p = s.positions_B[i];
        positions[names[i]] = p ? nlohmann::json{p->x(), p->y(), p->z()} : nlohmann::json();
      }
      j["position_B_m"] = positions;
      if (!s.position_error_m.empty()) j["position_error_m"] = s.position_error_m;
      for (std::size_t i = 0; t < untouched_steps && i < names.size(); ++i) {
        const auto it = scene_B.find(names[i]);
        if (it == scene_B.end() || !s.positions_B[i]) continue;
        const Eigen::Vector3d d = s.positions_B[i]->cast<double>() - it->second;
        j["scene_error_m"][names[i]] = {{"axis", d.head<2>().norm()}, {"top", d.z()}};
        axis_errors[names[i]].push_back(100.0 * d.head<2>().norm());
        top_errors[names[i]].push_back(100.0 * d.z());
      }
      if (!s.detections.warnings.empty()) j["warnings"] = s.detections.warnings;
      per_step.push_back(j);
      if (t > 0) track_ms.push_back(s.update_ms);
      for (const auto& [n, v] : s.iou) worst[n] = worst.count(n) ? std::min(worst[n], v) : v;
      for (const auto& [n, v] : s.position_error_m) errors[n].push_back(v * 100.0);
    }
    nlohmann::json summary = {{"episode", sa->episode},
                              {"demo", sa->demo},
                              {"camera", sa->camera},
                              {"instruction", task.language},
                              {"entities", entities.to_json()},
                              {"tracked", names},
                              {"gripper_from_kinematics", have_q},
                              {"pictures", pictures},
                              {"strip", strip_path},
                              {"detect_ms", tracked.front().update_ms},
                              {"track_update_ms", stats(track_ms)},
                              {"steps", per_step}};
    if (!worst.empty()) summary["worst_iou_vs_segmentation"] = worst;
    for (const auto& [n, e] : errors) summary["position_error_cm"][n] = stats(e);
    if (!axis_errors.empty()) summary["scene_error_steps"] = untouched_steps;
    for (const auto& [n, e] : axis_errors) summary["scene_axis_error_cm"][n] = stats(e);
    for (const auto& [n, e] : top_errors) summary["scene_top_error_cm"][n] = stats(e);
    std::ofstream(std::filesystem::path(sa->out) / "roi.json") << summary.dump(2) << "\n";
    nlohmann::json brief = summary;
    brief.erase("steps");
    std::cout << brief.dump(2) << "\n";
  });
}

void add_roi_bench_verb(CLI::App& bench) {
  struct Args {
    std::string out = "bench_roi.json", lexicon = "configs/lexicon.yaml", suite = "configs/suites/tabletop10.yaml",
                catalog = "configs/sim/objects.yaml";
    std::vector<std::string> dirs = {"test_data/tasks/libero_object", "test_data/tasks/tabletop10"};
    std::vector<std::string> track_tasks = {"pick_soda_can_green", "pick_sugar_box_orange", "pick_can_of_peas_orange"};
    int repeats = 200, size = 128;
  };
  auto a = std::make_shared<Args>();
  CLI::App* b = bench.add_subcommand(
      "roi",
      "Entity extraction time per instruction (entities_ms) over every BDDL task of --tasks, and the\n"
      "tracker's update time per frame (track_update_ms) through scripted grasp-and-carry episodes of\n"
      "--track-tasks in the bench (static camera at --size; frames are rendered first, then only the\n"
      "update is timed). Also: the first frame's detection (detect_ms) and the tracked masks' IoU\n"
      "against the simulator's segmentation (track_iou_x).");
  b->add_option("--out", a->out, "Output JSON")->capture_default_str();
  b->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--tasks", a->dirs, "Directories of BDDL files")->capture_default_str();
  b->add_option("--repeats", a->repeats, "Passes over the tasks")->capture_default_str()->check(CLI::Range(1, 100000));
  b->add_option("--suite", a->suite, "Suite of the tracking episodes")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--track-tasks", a->track_tasks, "Tasks of the tracking episodes")->capture_default_str();
  b->add_option("--catalog", a->catalog, "Object catalog (appearance prototypes)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  b->add_option("--size", a->size, "Image size (square)")->capture_default_str()->check(CLI::Range(32, 1024));
  b->callback([a] {
    const EntityExtractor extractor(Lexicon::load(a->lexicon));
    std::vector<std::pair<std::string, Vocabulary>> tasks;
    for (const std::string& dir : a->dirs) {
      if (!std::filesystem::is_directory(dir)) throw InvalidArgument("--tasks: no directory '" + dir + "'");
      for (const auto& f : std::filesystem::directory_iterator(dir)) {
        if (f.path().extension() != ".bddl") continue;
        const TaskSpec t = load_bddl(f.path().string());
        tasks.emplace_back(t.language, Vocabulary::from_task(t));
      }
    }
    if (tasks.empty()) throw InvalidArgument("--tasks: no BDDL files");
    std::vector<double> ms;
    std::size_t entities = 0;
    for (int r = 0; r < a->repeats; ++r) {
      for (const auto& [instruction, vocabulary] : tasks) {
        const auto t0 = std::chrono::steady_clock::now();
        const Entities e = extractor.extract(instruction, vocabulary);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        entities += e.objects.size() + e.locations.size();
      }
    }
    nlohmann::json metrics;
    metrics["entities_ms"] = stats(ms);
    metrics["entities_ms"]["instructions"] = tasks.size();
    metrics["entities_ms"]["entities_per_instruction"] = static_cast<double>(entities) / static_cast<double>(ms.size());

    // Tracking: record each episode's frames, then time the tracker on them.
    const Suite suite = Suite::load(a->suite);
    BenchSetup setup = BenchSetup::load(suite);
    const AppearanceCatalog catalog = AppearanceCatalog::load(a->catalog);
    std::vector<double> update_ms, detect_ms, ious;
    int episodes = 0, hidden = 0;
    for (const std::string& id : a->track_tasks) {
      const TaskSpec task = load_bddl(suite.task(id).bddl_path);
      auto sim = make_simulation(setup, task, 1, true);
      const CameraModel camera = sim->camera_model("agentview", a->size, a->size);
      std::vector<SequenceFrame> frames;
      ScriptedExpert expert(setup.robot);
      RolloutOptions options;
      options.render = true;
      ProgressBar bar("bench roi: " + id, suite.task(id).max_steps);
      const RolloutResult r = run_rollout(*sim, task, expert, options, [&](int step, const auto& rendered) {
        const RgbdFrame& f = rendered.at("agentview");
        frames.push_back(
            {f.rgb.width == a->size && f.rgb.height == a->size ? f : sim->render("agentview", a->size, a->size), camera,
             sim->robot_state().q});
        bar.update(step + 1);
      });
      bar.finish();
      if (!r.success) std::cerr << "bench roi: the expert failed " << id << " (" << r.failure << "); timed anyway\n";
      const Entities e = extractor.extract(task.language, Vocabulary::from_task(task));
      const auto names = entity_instances(e, task);
      const auto tracked = track_sequence(frames, names, instance_types(task), catalog, setup.robot, RoiOptions{},
                                          &sim->segment_names(), nullptr);
      for (std::size_t t = 0; t < tracked.size(); ++t) {
        (t == 0 ? detect_ms : update_ms).push_back(tracked[t].update_ms);
        // As in the tracker's test: an entity the arm mostly hides is not scored.
        for (const auto& [n, v] : tracked[t].iou) {
          const auto first = tracked.front().truth_pixels.find(n);
          if (first != tracked.front().truth_pixels.end() &&
              static_cast<double>(tracked[t].truth_pixels.at(n)) >=
                  kMostlyHiddenShare * static_cast<double>(first->second)) {
            ious.push_back(v);
          } else {
            ++hidden;
          }
        }
      }
      ++episodes;
    }
    metrics["track_update_ms"] = stats(update_ms);
    metrics["track_update_ms"]["episodes"] = episodes;
    metrics["track_update_ms"]["image_size"] = a->size;
    metrics["detect_ms"] = stats(detect_ms);
    metrics["track_iou_x"] = stats(ious);
    metrics["track_iou_x"]["hidden_not_scored"] = hidden;
    const nlohmann::json out = {{"bench", "roi"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
