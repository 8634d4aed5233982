// cavla train --config F --data DIR --out DIR [--ablate cot,depth,roi] [--finetune-from CKPT --lora-rank R]
// cavla bench policy [--config F | --checkpoint DIR] --out F.json
// Compiled when cavla_core (libtorch) was built; no libtorch header is included here.
#include <algorithm>
#include <cavla_common/config.hpp>
#include <cavla_common/task.hpp>
#include <cavla_core/narrative.hpp>
#include <cavla_core/policy.hpp>
#include <cavla_core/training.hpp>
#include <cavla_roi/detectors.hpp>
#include <cavla_roi/entities.hpp>
#include <cavla_sim/evaluation.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

#include "cli.hpp"
#include "plot.hpp"
#include "progress.hpp"
#include "task_roi.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {

namespace {

/// The episode files of --data: a file, or every .hdf5 of a directory (sorted).
std::vector<std::string> data_files(const std::vector<std::string>& data) {
  std::vector<std::string> files;
  for (const std::string& d : data) {
    if (fs::is_directory(d)) {
      std::vector<std::string> in;
      for (const auto& f : fs::directory_iterator(d)) {
        if (f.path().extension() == ".hdf5") in.push_back(f.path().string());
      }
      std::sort(in.begin(), in.end());
      files.insert(files.end(), in.begin(), in.end());
    } else if (fs::is_regular_file(d)) {
      files.push_back(d);
    } else {
      throw InvalidArgument("--data: no file or directory '" + d + "'");
    }
  }
  if (files.empty()) throw InvalidArgument("--data: no .hdf5 episodes");
  return files;
}

/// The solid objects of `scene` outside `entities` whose centre stands on one of the flat
/// `places` (tabletop10_cluttered's layouts): what the place token must find room beside.
std::vector<std::string> standing_on(const Scene& scene, const std::vector<std::string>& places,
                                     const std::vector<std::string>& entities) {
  std::vector<std::string> out;
  for (const PlacedObject& o : scene.objects) {
    if (o.shape == "area" || std::find(entities.begin(), entities.end(), o.name) != entities.end()) continue;
    for (const PlacedObject& p : scene.objects) {
      if (p.shape != "area" || std::find(places.begin(), places.end(), p.name) == places.end()) continue;
      const Eigen::Vector2d d = (o.X_BO.translation() - p.X_BO.translation()).head<2>().cwiseAbs();
      if ((d.array() <= 0.5 * p.size_m.head<2>().array()).all()) out.push_back(o.name);
    }
  }
  return out;
}

/// Training ROI masks from the recorded segmentation: the instruction's entities (cavla_roi)
/// and the gripper from the recorded joints, as the static camera's patch weights. The
/// segmentation ids name the bodies of the scene rebuilt from the demo's seed.
class SegmentationRoi {
 public:
  SegmentationRoi(const BenchSetup& setup, const std::string& lexicon, const ModelOptions& model)
      : setup_(setup), extractor_(Lexicon::load(lexicon)), model_(model) {
    options_.grid_rows = options_.grid_cols = model.static_grid;
  }
  std::optional<RoiSample> operator()(const std::string& file, const Episode& e, int step) {
    const std::string key = file + "#" + e.name;
    if (key != key_) {
      key_ = key;
      names_.reset();
      holds_.clear();
      EpisodeReader reader(file);
      info_ = reader.info();
      if (info_.bddl_file_content.empty() || !e.seed || !e.segmentation.count(model_.static_camera))
        return std::nullopt;
      const TaskSpec task = parse_bddl(info_.bddl_file_content, info_.bddl_file_name);
      const auto sim = make_simulation(setup_, task, *e.seed, true);
      names_ = sim->segment_names();
      const Entities found = extractor_.extract(task.language, Vocabulary::from_task(task));
      entities_ = entity_instances(found, task);
      places_.clear();
      for (const Entity& x : found.locations) places_.push_back(entity_instance(x, task));
      occupants_ = standing_on(sim->scene(), places_, entities_);
    }
    if (!names_) return std::nullopt;
    const RgbdFrame frame = recorded_frame(e, model_.static_camera, step);
    const CameraModel camera = recorded_camera(info_, e, model_.static_camera, step);
    SegmentationDetector detector(*names_);
    const Detections d = detector.detect(frame, camera, entities_);
    std::vector<const Mask*> parts;
    for (const auto& x : d.found) parts.push_back(&x.mask);
    Mask gripper;
    if (e.joint_states.rows() == e.length()) {
      gripper = gripper_mask(setup_.robot, e.joint_states.row(step).transpose(), camera);
      parts.push_back(&gripper);
    }
    const RoiMask roi = make_roi_mask(camera.width, camera.height, parts, options_);
    if (roi.coverage != RoiCoverage::kPartial) return std::nullopt;
    // The place token as the loop reads it: with room beside what stands on the place.
    Detections seen = d;
    if (!occupants_.empty()) {
      const Detections o = detector.detect(frame, camera, occupants_);
      seen.found.insert(seen.found.end(), o.found.begin(), o.found.end());
    }
    // With hold_hidden_entities, the objects the hand hides as the loop holds them (TaskRoi): the
    // steps come in order, so each view is the last clear one among the steps read. Without, no
    // name is held and the scene is the frame's.
    const HeldViews views =
        hold_views(seen, frame.depth, held_names(entities_, places_, {}, model_.hold_hidden_entities), holds_);
    return RoiSample{roi.patch_weights,
                     entity_positions_B(views.scene, entities_, views.depth_m ? *views.depth_m : frame.depth, camera,
                                        entity_position_from(model_.entity_position), places_, occupants_)};
  }

 private:
  const BenchSetup& setup_;
  EntityExtractor extractor_;
  ModelOptions model_;
  RoiOptions options_;
  std::string key_;
  EpisodeFileInfo info_;
  std::optional<std::vector<std::string>> names_;
  std::vector<std::string> entities_;
  std::vector<std::string> places_;        // the entities that are places
  std::vector<std::string> occupants_;     // the other objects standing on one from the start
  std::map<std::string, ViewHold> holds_;  // with hold_hidden_entities: of this episode's objects
};

void write_loss_png(const std::string& path, const std::vector<TrainMetrics>& metrics) {
  Series train{"train L1", {}, {}, palette(0)}, val{"validation L1", {}, {}, palette(1), true};
  for (const auto& m : metrics) {
    train.x.push_back(m.step);
    train.y.push_back(m.train_l1);
    if (m.val_l1) {
      val.x.push_back(m.step);
      val.y.push_back(*m.val_l1);
    }
  }
  Chart c{"Training loss (normalized L1)", "step", "L1", {train, val}};
  write_charts_png(path, {c});
}

}  // namespace

void add_policy_verbs(CLI::App& app) {
  struct Args {
    std::string config = "configs/train/default.yaml", out, ablate, finetune, depth = "configs/depth/default.yaml",
                suite = "configs/suites/tabletop10.yaml", lexicon = "configs/lexicon.yaml";
    std::vector<std::string> data;
    int lora_rank = 0, frame_stride = 1, steps = 0;
    std::optional<double> mirror_rate;
    std::optional<int> shift_px;
    bool resume = false, hold_hidden = false, skip_rest_starts = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* train = app.add_subcommand(
      "train",
      "Train the 3D-CAVLA policy on demonstrations in the LIBERO HDF5 layout (--data: files or\n"
      "directories of .hdf5). Narratives come from the config's cot: provider, once per task; ROI\n"
      "masks from the recorded segmentation (the instruction's entities and the gripper). Writes\n"
      "OUT/checkpoint/ (model.json, weights.pt, depth.yaml; adapters.pt with LoRA), OUT/metrics.csv,\n"
      "OUT/loss.png and OUT/train.json. --ablate removes CoT (plain instruction), depth tokens or ROI\n"
      "pooling, for the paper's ablation table. --resume continues OUT/checkpoint.");
  train->add_option("--config", a->config, "Training config")->capture_default_str()->check(CLI::ExistingFile);
  train->add_option("--data", a->data, "Episode files or directories")->required();
  train->add_option("--out", a->out, "Output directory")->required();
  train->add_option("--ablate", a->ablate, "Comma-separated: cot, depth, roi");
  train
      ->add_option("--finetune-from", a->finetune,
                   "Checkpoint to fine-tune: the config's network, which may add the TCP velocity to the "
                   "proprioception (model.proprio_velocity; its new inputs start at zero weight) and may grow "
                   "a one-chunk head into several proposals (model.action_hypotheses; each starts as a copy)")
      ->check(CLI::ExistingDirectory);
  train->add_option("--lora-rank", a->lora_rank, "LoRA rank (with --finetune-from): freeze the base, train adapters")
      ->check(CLI::Range(0, 1024));
  train->add_option("--frame-stride", a->frame_stride, "Use every n-th recorded step")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  train->add_option("--steps", a->steps, "Override the config's optimizer steps")->check(CLI::Range(1, 100000000));
  train
      ->add_option("--mirror-rate", a->mirror_rate,
                   "Override the config's mirror_rate: the share of samples mirrored left to right "
                   "(the scene's y -> -y)")
      ->check(CLI::Range(0.0, 1.0));
  train
      ->add_option("--shift-px", a->shift_px,
                   "Override the config's shift_px: the largest random image shift, px (0: none; the "
                   "wrist camera's 4 px are about 1 cm at the grasp)")
      ->check(CLI::Range(0, 64));
  train->add_flag("--skip-rest-starts", a->skip_rest_starts,
                  "Set the config's training.skip_rest_starts: drop the samples where the arm stands still "
                  "and is about to move (the start of each of the expert's minimum-jerk moves)");
  train->add_flag("--hold-hidden-entities", a->hold_hidden,
                  "Set the config's model.hold_hidden_entities: read each object entity from its last "
                  "clear view while something in front hides it (a fine-tuning may change it)");
  train->add_option("--depth-config", a->depth, "Depth branch config")->capture_default_str()->check(CLI::ExistingFile);
  train->add_option("--suite", a->suite, "Suite whose robot and catalog rebuild the scenes (ROI masks)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  train->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  train->add_flag("--resume", a->resume, "Continue from OUT/checkpoint");
  train->callback([a] {
    PolicyConfig config = PolicyConfig::load(a->config);
    if (a->steps > 0) config.training.steps = a->steps;
    if (a->mirror_rate) config.training.mirror_rate = *a->mirror_rate;
    if (a->shift_px) config.training.shift_px = *a->shift_px;
    if (a->hold_hidden) config.model.hold_hidden_entities = true;
    if (a->skip_rest_starts) config.training.skip_rest_starts = true;
    std::set<std::string> ablate;
    for (std::size_t b = 0; b < a->ablate.size();) {
      const std::size_t e = std::min(a->ablate.find(',', b), a->ablate.size());
      const std::string x = a->ablate.substr(b, e - b);
      if (x == "cot")
        config.model.use_cot = false;
      else if (x == "depth")
        config.model.use_depth = false;
      else if (x == "roi")
        config.model.use_roi = false, config.model.roi_entities = 0;
      else if (!x.empty())
        throw InvalidArgument("--ablate: unknown '" + x + "' (cot, depth or roi)");
      ablate.insert(x);
      b = e + 1;
    }
    if (a->lora_rank > 0 && a->finetune.empty()) throw InvalidArgument("--lora-rank needs --finetune-from CKPT");
    const auto files = data_files(a->data);
    const ConfigNode root = ConfigNode::load_file(a->config);
    const std::unique_ptr<NarrativeProvider> narrator =
        root.has("cot") ? make_narrator(root.child("cot"), fs::path(a->config).parent_path().string())
                        : std::make_unique<Decomposer>();
    Trainer trainer(config, a->out);
    if (!a->finetune.empty()) trainer.finetune_from(a->finetune, a->lora_rank);
    const Suite suite = Suite::load(a->suite);
    const BenchSetup setup = BenchSetup::load(suite);
    SegmentationRoi roi(setup, a->lexicon, config.model);
    {
      std::optional<ProgressBar> bar;
      trainer.load_data(files, *narrator, std::ref(roi), a->depth, a->frame_stride, [&](int done, int total) {
        if (!bar) bar.emplace("train: reading demos", total);
        bar->update(done);
      });
      if (bar) bar->finish();
    }
    if (a->resume && trainer.resume()) std::cerr << "train: resumed from " << a->out << "/checkpoint\n";
    ProgressBar bar("train", config.training.steps);
    const TrainSummary s = trainer.run([&](const TrainMetrics& m, int steps) {
      char note[160];
      std::snprintf(note, sizeof note, "loss %.4f%s", m.train_l1,
                    m.val_l1 ? (std::string("  val L1 ") + std::to_string(*m.val_l1).substr(0, 6)).c_str() : "");
      (void)steps;
      bar.update(m.step, note);
    });
    bar.finish();
    write_loss_png((fs::path(a->out) / "loss.png").string(), s.metrics);
    nlohmann::json j = {{"checkpoint", s.checkpoint},
                        {"steps", s.steps},
                        {"demos", s.demos},
                        {"train_samples", s.train_samples},
                        {"val_samples", s.val_samples},
                        {"parameters", s.parameters},
                        {"wall_s", s.wall_s},
                        {"ablate", std::vector<std::string>(ablate.begin(), ablate.end())},
                        {"mirror_rate", config.training.mirror_rate},
                        {"shift_px", config.training.shift_px},
                        {"skip_rest_starts", config.training.skip_rest_starts},
                        {"warnings", s.warnings}};
    if (!s.metrics.empty() && s.metrics.back().val_l1) {
      j["val_l1"] = *s.metrics.back().val_l1;
      j["val_position_cm"] = *s.metrics.back().val_position_cm;
      j["val_gripper_accuracy"] = *s.metrics.back().val_gripper_accuracy;
    }
    std::ofstream(fs::path(a->out) / "train.json") << j.dump(2) << "\n";
    std::cout << j.dump(2) << "\n";
  });
}

void add_export_verb(CLI::App& app) {
  struct Args {
    std::string checkpoint, out;
  };
  auto a = std::make_shared<Args>();
  CLI::App* x = app.add_subcommand(
      "export",
      "Export a checkpoint as one self-contained TorchScript file: the network traced at batch 1,\n"
      "with the tokenizer, normalizers (model.json) and depth.yaml inside. Every --policy and\n"
      "--checkpoint option takes the file in place of the directory; any libtorch program loads it\n"
      "with torch::jit::load (arguments: see CavlaPolicy::export_torchscript). Prints a JSON summary.");
  x->add_option("--checkpoint", a->checkpoint, "Checkpoint directory")->required()->check(CLI::ExistingDirectory);
  x->add_option("--out", a->out, "TorchScript file to write (e.g. policy.pt)")->required();
  x->callback([a] {
    CavlaPolicy policy = CavlaPolicy::load(a->checkpoint);
    policy.export_torchscript(a->out);
    // Loaded back, so that a file that does not load is never reported as written.
    const CavlaPolicy loaded = CavlaPolicy::load(a->out);
    const nlohmann::json j = {{"checkpoint", a->checkpoint},
                              {"out", a->out},
                              {"bytes", fs::file_size(a->out)},
                              {"parameters", loaded.info().parameters},
                              {"model", loaded.info().model.to_json()}};
    std::cout << j.dump(2) << "\n";
  });
}

void add_policy_bench_verb(CLI::App& bench) {
  struct Args {
    std::string config = "configs/train/default.yaml", checkpoint, out = "bench_policy.json",
                episode = "test_data/episodes/bench/pick_soda_can_green.hdf5", depth = "configs/depth/default.yaml";
    int steps = 200, threads = 2;
  };
  auto a = std::make_shared<Args>();
  CLI::App* b = bench.add_subcommand(
      "policy",
      "Time one policy step (policy_step_ms): depth tokens from both cameras' RGB-D, the vision,\n"
      "proprioception and fusion passes, and the chunk's decoding, at batch 1, on the frames of a\n"
      "recorded episode. With --checkpoint, that model; else an untrained one of --config's shape\n"
      "(the time depends on the shape only).");
  b->add_option("--config", a->config, "Model config (without --checkpoint)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  b->add_option("--checkpoint", a->checkpoint, "Checkpoint directory or TorchScript export")->check(CLI::ExistingPath);
  b->add_option("--episode", a->episode, "Recorded frames to act on")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--depth-config", a->depth, "Depth config (without --checkpoint)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  b->add_option("--steps", a->steps, "Timed steps")->capture_default_str()->check(CLI::Range(1, 100000));
  b->add_option("--threads", a->threads, "libtorch threads")->capture_default_str()->check(CLI::Range(1, 256));
  b->add_option("--out", a->out, "Output JSON")->capture_default_str();
  b->callback([a] {
    CavlaPolicy::set_threads(a->threads);
    EpisodeReader reader(a->episode);
    const Episode e = reader.read(0);
    const std::string instruction = reader.info().instruction;
    Decomposer decomposer;
    const Narrative narrative = decomposer.narrate(instruction);
    CavlaPolicy policy = a->checkpoint.empty()
                             ? CavlaPolicy::untrained(PolicyConfig::load(a->config).model, a->depth, {narrative.text()})
                             : CavlaPolicy::load(a->checkpoint);
    const ModelOptions& m = policy.info().model;
    TaskContext task{instruction, narrative, std::nullopt, {}};
    if (m.use_roi) task.roi_weights = Eigen::MatrixXf::Constant(m.static_grid, m.static_grid, 0.25f);
    // Two seen entities, so that their tokens are timed too.
    task.entity_positions_B = {Eigen::Vector3f(0.6f, 0.1f, 0.05f), Eigen::Vector3f(0.7f, -0.2f, 0.0f)};
    std::vector<double> ms;
    ProgressBar bar("bench policy", a->steps);
    for (int i = 0; i < a->steps + 5; ++i) {
      const int t = i % e.length();
      const PolicyInput in = recorded_input(reader.info(), e, m.cameras, t);
      const auto t0 = std::chrono::steady_clock::now();
      const ActionChunk chunk = policy.act(in, task);
      const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (chunk.waypoints.size() != static_cast<std::size_t>(m.chunk))
        throw Error("bench policy: a chunk of the wrong size");
      if (i >= 5) {  // the first steps warm libtorch's allocator and caches
        ms.push_back(dt);
        bar.update(i - 4);
      }
    }
    bar.finish();
    nlohmann::json metrics;
    metrics["policy_step_ms"] = stats(ms);
    metrics["policy_step_ms"]["chunk"] = m.chunk;
    metrics["policy_step_ms"]["image_size"] = m.image_size;
    metrics["policy_step_ms"]["cameras"] = m.cameras.size();
    metrics["policy_step_ms"]["depth_points"] = m.depth_points;
    metrics["policy_step_ms"]["threads"] = a->threads;
    metrics["policy_params_count"] = {{"value", policy.info().parameters}};
    const nlohmann::json out = {{"bench", "policy"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
