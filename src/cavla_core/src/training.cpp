#include "cavla_core/training.hpp"

#include <cavla_common/errors.hpp>
#include <cavla_depth/processing.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "checkpoint.hpp"
#include "tensors.hpp"

namespace fs = std::filesystem;

namespace cavla {

using namespace core_detail;

namespace {

/// One training sample: a recorded step.
struct Sample {
  std::vector<torch::Tensor> images;  // per camera: 3 x S x S uint8 (memory: a quarter of float)
  std::vector<torch::Tensor> points;  // per camera: N x 3 float (with depth)
  std::vector<bool> has_depth;
  Eigen::VectorXf proprio;                                   // raw, ModelOptions::proprio_dims
  Eigen::Matrix<float, Eigen::Dynamic, kActionDims> target;  // raw, K x 10
  int text = 0;                                              // index into Impl::texts
  std::optional<Eigen::MatrixXf> roi;
  std::vector<std::optional<Eigen::Vector3f>> entities_B;  // with the ROI: its entities' positions (top-face centres)
  int demo = 0;
};

/// `parent` (checkpoint `dir`, `c`) grown into `grown`'s network, which may also read the TCP
/// velocity and may propose more chunks (ModelOptions::action_hypotheses). The same weights, and
/// zero weights from the new inputs, so that it acts as before until training gives them a use.
/// Each new proposal starts as a copy of the parent's one, its last layer nudged by a little
/// noise (`rng`), so that winner-takes-all training can pull the copies apart; the scores start
/// fresh.
CavlaNet grown_network(CavlaNet& parent, const std::string& dir, const Checkpoint& c, ModelOptions grown,
                       std::mt19937_64& rng) {
  const std::int64_t H = grown.action_hypotheses;
  if (!grown.vision_encoder.empty()) grown.vision_encoder = (fs::path(dir) / kVisionEncoderFile).string();
  CavlaNet net(grown, static_cast<std::int64_t>(c.tokenizer.size()));
  std::map<std::string, torch::Tensor> from;
  for (auto& [name, t] : named_state(parent, false)) from.emplace(name, t);
  torch::NoGradGuard no_grad;
  std::normal_distribution<float> noise(0.0f, 1.0f);
  for (auto& [name, t] : named_state(net, false)) {
    const auto it = from.find(name);
    if (it == from.end() && name.rfind("head_score.", 0) == 0) continue;  // new: as initialized
    if (it == from.end()) throw CoreError("growing '" + dir + "': it has no tensor '" + name + "'");
    const torch::Tensor& old = it->second;
    if (old.sizes() == t.sizes()) {
      t.copy_(old);
    } else if (name == "proprio.0.weight" && old.size(1) == kProprioDims) {
      t.zero_();
      t.narrow(1, 0, kProprioDims).copy_(old);
    } else if ((name == "head.2.weight" || name == "head.2.bias") && old.size(0) == kActionDims) {
      t.copy_(old.repeat(name == "head.2.bias" ? std::vector<std::int64_t>{H} : std::vector<std::int64_t>{H, 1}));
      if (name == "head.2.weight") {
        // 2% of the layer's own spread: the copies differ, and each acts about as the parent did.
        const float scale = 0.02f * old.std().item<float>();
        std::vector<float> n(static_cast<std::size_t>(t.numel()));
        for (float& x : n) x = scale * noise(rng);
        t.add_(torch::tensor(n).view(t.sizes()));
      }
    } else {
      throw CoreError("growing '" + dir + "': tensor '" + name + "' changed shape");
    }
  }
  return net;
}

}  // namespace

bool is_idle_step(const Episode& e, int t, int chunk) {
  const int T = e.length();
  if (t < 0 || t >= T) throw CoreError("idle check: step " + std::to_string(t) + " of " + std::to_string(T));
  const double command = e.waypoints(t, 7);
  if (e.gripper_states.rows() == T && T > 0) {
    const Eigen::VectorXd width = e.gripper_states.rowwise().sum();
    const bool fingers_closed = width(t) < width.maxCoeff() - 0.004;
    if (fingers_closed != (command >= 0.5)) return false;  // the fingers have yet to follow
  }
  const auto now = encode_waypoint(recorded_pose(e, t), command);
  for (int k = 0; k < chunk; ++k) {
    const int r = std::min(T - 1, t + 1 + k);
    const auto a = encode_waypoint(recorded_pose(e, r), e.waypoints(r, 7));
    if ((a.head<3>() - now.head<3>()).norm() > 1e-3f || (a.segment<6>(3) - now.segment<6>(3)).norm() > 0.0175f ||
        a(9) != now(9)) {
      return false;
    }
  }
  return true;
}

bool is_rest_start(const Episode& e, int t, int chunk) {
  const int T = e.length();
  if (t < 0 || t >= T) throw CoreError("rest-start check: step " + std::to_string(t) + " of " + std::to_string(T));
  constexpr double kStillM = 5e-4, kMovesM = 2e-3;
  const Eigen::Vector3d p = recorded_pose(e, t).translation();
  if (t > 0 && (p - recorded_pose(e, t - 1).translation()).norm() >= kStillM) return false;
  const int last = std::min(T - 1, t + chunk);
  for (int r = t + 1; r <= last; ++r) {
    if ((e.waypoints(r, 7) >= 0.5) != (e.waypoints(t, 7) >= 0.5)) return false;  // a grasp or a release
  }
  return (recorded_pose(e, last).translation() - p).norm() > kMovesM;
}

struct Trainer::Impl {
  PolicyConfig config;
  std::string out;
  std::vector<Sample> samples;
  std::vector<std::string> texts;
  std::vector<torch::Tensor> text_ids;  // per text: L int64
  std::vector<int> train, val;
  Tokenizer tokenizer;
  Normalizer actions, proprio;
  std::string depth_yaml;
  CavlaNet net{nullptr};
  std::unique_ptr<torch::optim::AdamW> optimizer;
  int step = 0, demos = 0;
  int lora_rank = 0;
  double lora_alpha = 16.0;
  std::optional<Checkpoint> parent;  // fine-tuning: the checkpoint's tokenizer and normalizers
  std::vector<std::string> warnings;
  std::mt19937_64 rng;
  std::int64_t roi_drawn = 0, roi_enabled = 0;
  std::vector<TrainMetrics> metrics;
  // The running mean of the training loss since the last validation row, and the wall time of
  // the runs before a resume: kept in the checkpoint, so that a resumed run writes the same
  // metrics.csv as one that was never cut off (elapsed_s aside).
  double loss_sum = 0.0;
  int loss_n = 0;
  double elapsed_before_s = 0.0;
  nlohmann::json data_record = nlohmann::json::array();

  Checkpoint checkpoint() const {
    Checkpoint c;
    c.model = config.model;
    c.tokenizer = tokenizer;
    c.actions = actions;
    c.proprio = proprio;
    c.lora_rank = lora_rank;
    c.lora_alpha = lora_alpha;
    c.training = {{"step", step},
                  {"steps", config.training.steps},
                  {"data", data_record},
                  {"train_samples", train.size()},
                  {"val_samples", val.size()},
                  {"seed", config.training.seed}};
    if (!metrics.empty() && metrics.back().val_l1) {
      c.training["val_l1"] = *metrics.back().val_l1;
      c.training["val_position_cm"] = *metrics.back().val_position_cm;
      c.training["val_gripper_accuracy"] = *metrics.back().val_gripper_accuracy;
    }
    return c;
  }

  /// The tensors of samples `idx`: the batch and its normalized targets (B x K x 10).
  std::pair<PolicyBatch, torch::Tensor> batch(const std::vector<int>& idx, bool augment) {
    const ModelOptions& o = config.model;
    const TrainingOptions& t = config.training;
    const auto B = static_cast<std::int64_t>(idx.size());
    PolicyBatch b;
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::bernoulli_distribution keep_roi(1.0 - t.roi_disable_rate);
    // Drawn only when mirroring is on, so that configs without it draw the same numbers as before.
    std::vector<bool> mirror(idx.size(), false);
    if (augment && t.mirror_rate > 0.0) {
      std::bernoulli_distribution draw(t.mirror_rate);
      for (std::size_t j = 0; j < idx.size(); ++j) mirror[j] = draw(rng);
    }
    for (std::size_t c = 0; c < o.cameras.size(); ++c) {
      std::vector<torch::Tensor> images, points;
      for (std::size_t j = 0; j < idx.size(); ++j) {
        const int i = idx[j];
        torch::Tensor img = samples[static_cast<std::size_t>(i)].images[c].to(torch::kFloat32).div(255.0);
        // Both cameras' image x runs along the base frame's y (see ARCHITECTURE.md for the wrist's).
        if (mirror[j]) img = img.flip({2});
        if (augment) {
          if (t.shift_px > 0) {
            std::uniform_int_distribution<int> shift(0, 2 * t.shift_px);
            const int dx = shift(rng), dy = shift(rng), s = o.image_size;
            img = torch::nn::functional::pad(img.unsqueeze(0), torch::nn::functional::PadFuncOptions(
                                                                   {t.shift_px, t.shift_px, t.shift_px, t.shift_px})
                                                                   .mode(torch::kReplicate))
                      .squeeze(0)
                      .slice(1, dy, dy + s)
                      .slice(2, dx, dx + s);
          }
          const double brightness = 1.0 + t.brightness * u(rng), contrast = 1.0 + t.contrast * u(rng),
                       saturation = 1.0 + t.saturation * u(rng);
          img = img * brightness;
          img = (img - img.mean()) * contrast + img.mean();
          const torch::Tensor grey = img.mean(0, true);
          img = ((img - grey) * saturation + grey).clamp(0.0, 1.0);
        }
        images.push_back(img);
        if (o.use_depth) {
          const torch::Tensor& p = samples[static_cast<std::size_t>(i)].points[c];  // N x 3, base frame
          points.push_back(mirror[j] ? p * torch::tensor({1.0f, -1.0f, 1.0f}) : p);
        }
      }
      b.images[o.cameras[c]] = torch::stack(images);
      if (o.use_depth) b.points[o.cameras[c]] = torch::stack(points);
    }
    std::vector<float> proprio_v, target_v, roi_v;
    std::vector<std::uint8_t> has_depth_v, roi_on_v;
    std::vector<torch::Tensor> texts_v, entities_v;
    const int G = o.static_grid;
    const bool entities = o.reads_entities();
    std::normal_distribution<float> entity_noise(0.0f, static_cast<float>(t.entity_noise_m));
    for (std::size_t j = 0; j < idx.size(); ++j) {
      const Sample& s = samples[static_cast<std::size_t>(idx[j])];
      const Eigen::VectorXf raw_proprio = mirror[j] ? mirror_proprio(s.proprio) : s.proprio;
      Eigen::VectorXf p = proprio.normalize(raw_proprio);
      if (augment && t.proprio_noise > 0.0) {
        std::normal_distribution<float> noise(0.0f, static_cast<float>(t.proprio_noise));
        for (int d = 0; d < kProprioDims; ++d) {  // the pose and joints only
          if (d != kProprioGripperIndex) p(d) += noise(rng);
        }
      }
      proprio_v.insert(proprio_v.end(), p.data(), p.data() + p.size());
      for (int k = 0; k < o.chunk; ++k) {
        const Eigen::Matrix<float, kActionDims, 1> raw = s.target.row(k).transpose();
        const Eigen::VectorXf a = actions.normalize(mirror[j] ? mirror_action(raw) : raw);
        target_v.insert(target_v.end(), a.data(), a.data() + a.size());
      }
      for (const bool h : s.has_depth) has_depth_v.push_back(h ? 1 : 0);
      texts_v.push_back(text_ids[static_cast<std::size_t>(s.text)]);
      const bool have = s.roi.has_value();
      bool on = have;
      if (have && augment) {
        on = keep_roi(rng);
        ++roi_drawn;
        roi_enabled += on ? 1 : 0;
      }
      roi_on_v.push_back(on ? 1 : 0);
      for (int r = 0; r < G; ++r) {
        for (int c = 0; c < G; ++c) roi_v.push_back(have ? (*s.roi)(r, mirror[j] ? G - 1 - c : c) : 0.0f);
      }
      if (entities) {
        std::vector<std::optional<Eigen::Vector3f>> p_B = s.entities_B;
        if (mirror[j]) {
          for (auto& e : p_B) {
            if (e) e->y() = -e->y();
          }
        }
        if (augment && t.entity_noise_m > 0.0) {
          for (auto& p : p_B) {
            if (p) *p += Eigen::Vector3f(entity_noise(rng), entity_noise(rng), entity_noise(rng));
          }
        }
        entities_v.push_back(entities_tensor(p_B, raw_proprio.head<3>(), o.roi_entities));
      }
    }
    b.proprio = torch::tensor(proprio_v).view({B, o.proprio_dims()});
    if (o.use_depth) {
      b.has_depth = torch::tensor(has_depth_v, torch::kUInt8)
                        .view({B, static_cast<std::int64_t>(o.cameras.size())})
                        .to(torch::kBool);
    }
    b.text = torch::stack(texts_v);
    b.roi_weights = torch::tensor(roi_v).view({B, G, G});
    b.roi_enabled = torch::tensor(roi_on_v, torch::kUInt8).to(torch::kBool);
    if (entities) b.entities = torch::stack(entities_v);
    return {b, torch::tensor(target_v).view({B, o.chunk, kActionDims})};
  }

  /// Normalized L1, position error (cm) and gripper accuracy on the validation samples: at
  /// most 512 of them, evenly spread over the demos, during training (`all` = false), every one
  /// at the end.
  TrainMetrics validate(bool all) {
    torch::NoGradGuard no_grad;
    net->eval();
    std::vector<int> use = val.empty() ? train : val;
    if (!all && use.size() > 512) {
      std::vector<int> sub;
      for (std::size_t k = 0; k < 512; ++k) sub.push_back(use[k * use.size() / 512]);
      use = sub;
    }
    double l1 = 0.0, pos = 0.0, grip = 0.0;
    std::int64_t n = 0, waypoints = 0;
    const torch::Tensor q01 = torch::from_blob(actions.q01.data(), {kActionDims}, torch::kFloat32).clone();
    const torch::Tensor q99 = torch::from_blob(actions.q99.data(), {kActionDims}, torch::kFloat32).clone();
    for (std::size_t b0 = 0; b0 < use.size(); b0 += 32) {
      const std::vector<int> idx(use.begin() + static_cast<long>(b0),
                                 use.begin() + static_cast<long>(std::min(use.size(), b0 + 32)));
      auto [batch_in, target] = batch(idx, false);
      const torch::Tensor pred = net->forward(batch_in);
      l1 += action_l1(pred, target).mean().item<double>() * static_cast<double>(idx.size());
      const torch::Tensor raw_p = q01 + (pred + 1.0) * 0.5 * (q99 - q01);
      const torch::Tensor raw_t = q01 + (target + 1.0) * 0.5 * (q99 - q01);
      pos += (raw_p.slice(2, 0, 3) - raw_t.slice(2, 0, 3)).norm(2, 2).sum().item<double>() * 100.0;
      grip += raw_p.select(2, 9).ge(0.5).eq(raw_t.select(2, 9).ge(0.5)).sum().item<double>();
      n += static_cast<std::int64_t>(idx.size());
      waypoints += static_cast<std::int64_t>(idx.size()) * config.model.chunk;
    }
    net->train();
    TrainMetrics m;
    m.val_l1 = l1 / static_cast<double>(std::max<std::int64_t>(1, n));
    m.val_position_cm = pos / static_cast<double>(std::max<std::int64_t>(1, waypoints));
    m.val_gripper_accuracy = grip / static_cast<double>(std::max<std::int64_t>(1, waypoints));
    return m;
  }

  double lr_at(int s) const {
    const TrainingOptions& t = config.training;
    if (s < t.warmup_steps) return t.lr * static_cast<double>(s + 1) / static_cast<double>(t.warmup_steps);
    const double progress =
        static_cast<double>(s - t.warmup_steps) / static_cast<double>(std::max(1, t.steps - t.warmup_steps));
    const double cosine = 0.5 * (1.0 + std::cos(M_PI * std::min(1.0, progress)));
    return t.lr * (t.lr_min_ratio + (1.0 - t.lr_min_ratio) * cosine);
  }

  void make_optimizer() {
    std::vector<torch::Tensor> trainable;
    for (const auto& p : net->parameters(true)) {
      if (p.requires_grad()) trainable.push_back(p);
    }
    optimizer = std::make_unique<torch::optim::AdamW>(
        trainable, torch::optim::AdamWOptions(config.training.lr).weight_decay(config.training.weight_decay));
  }

  void save(const std::string& dir, double elapsed_s) {
    save_checkpoint(dir, net, checkpoint(), depth_yaml);
    torch::save(*optimizer, (fs::path(dir) / "optimizer.pt").string());
    std::ostringstream rng_state;
    rng_state << rng;
    nlohmann::json rows = nlohmann::json::array();
    for (const TrainMetrics& r : metrics) {
      nlohmann::json row = {{"step", r.step}, {"lr", r.lr}, {"train_l1", r.train_l1}, {"elapsed_s", r.elapsed_s}};
      if (r.val_l1) {
        row["val_l1"] = *r.val_l1;
        row["val_position_cm"] = *r.val_position_cm;
        row["val_gripper_accuracy"] = *r.val_gripper_accuracy;
      }
      rows.push_back(std::move(row));
    }
    std::ofstream(fs::path(dir) / "trainer_state.json")
        << nlohmann::json{{"step", step},           {"rng", rng_state.str()},
                          {"roi_drawn", roi_drawn}, {"roi_enabled", roi_enabled},
                          {"metrics", rows},        {"loss_sum", loss_sum},
                          {"loss_n", loss_n},       {"elapsed_s", elapsed_s}}
               .dump(2);
  }

  void write_metrics_csv() const {
    std::ofstream csv(fs::path(out) / "metrics.csv");
    csv << "step,lr,train_l1,val_l1,val_position_cm,val_gripper_accuracy,elapsed_s\n";
    for (const TrainMetrics& m : metrics) {
      csv << m.step << "," << m.lr << "," << m.train_l1 << ",";
      if (m.val_l1)
        csv << *m.val_l1 << "," << *m.val_position_cm << "," << *m.val_gripper_accuracy;
      else
        csv << ",,";
      csv << "," << m.elapsed_s << "\n";
    }
  }
};

Trainer::Trainer(PolicyConfig config, std::string out_dir) : impl_(std::make_unique<Impl>()) {
  config.model.validate();
  impl_->config = std::move(config);
  impl_->out = std::move(out_dir);
  impl_->rng.seed(impl_->config.training.seed);
}

Trainer::~Trainer() = default;

const PolicyConfig& Trainer::config() const { return impl_->config; }

double Trainer::roi_enabled_share() const {
  return impl_->roi_drawn == 0 ? 0.0 : static_cast<double>(impl_->roi_enabled) / static_cast<double>(impl_->roi_drawn);
}

void Trainer::load_data(const std::vector<std::string>& files, NarrativeProvider& narrator, const RoiSource& roi,
                        const std::string& depth_config_path, int frame_stride,
                        const std::function<void(int, int)>& progress) {
  Impl& m = *impl_;
  ModelOptions& o = m.config.model;
  if (files.empty()) throw CoreError("no training files");
  if (frame_stride < 1) throw CoreError("frame_stride must be >= 1, got " + std::to_string(frame_stride));
  m.depth_yaml = read_text(depth_config_path);
  DepthConfig depth = DepthConfig::load(depth_config_path);
  depth.num_points = o.depth_points;
  DepthBranch branch(depth);
  // Narratives once per instruction, never per step.
  std::map<std::string, int> text_of;
  int total = 0;
  for (const auto& f : files) total += static_cast<int>(EpisodeReader(f).num_demos());
  int done = 0;
  for (const std::string& file : files) {
    EpisodeReader reader(file);
    const EpisodeFileInfo& info = reader.info();
    for (const std::string& cam : o.cameras) {
      if (std::none_of(info.cameras.begin(), info.cameras.end(), [&](const CameraModel& c) { return c.name == cam; })) {
        std::string have;
        for (const auto& c : info.cameras) have += (have.empty() ? "" : ", ") + c.name;
        throw CoreError(file + ": the model reads camera '" + cam +
                        "', the file has: " + (have.empty() ? "none" : have));
      }
    }
    const std::string instruction = info.instruction;
    const Narrative narrative = narrator.narrate(instruction);
    for (const auto& w : narrative.warnings) m.warnings.push_back(file + ": " + w);
    const std::string text = policy_text(instruction, narrative, o.use_cot);
    if (!text_of.count(text)) {
      text_of[text] = static_cast<int>(m.texts.size());
      m.texts.push_back(text);
    }
    m.data_record.push_back(
        {{"file", file}, {"instruction", instruction}, {"narrative", narrative.text()}, {"demos", reader.num_demos()}});
    auto& record = m.data_record.back();
    int idle = 0, rest_starts = 0, roi_steps = 0;
    std::vector<int> entities_seen(static_cast<std::size_t>(o.use_roi ? o.roi_entities : 0), 0);
    for (std::size_t d = 0; d < reader.num_demos(); ++d) {
      const Episode e = reader.read(d);
      const int T = e.length();
      if (o.use_depth && !e.depth.count(o.cameras.front())) {
        m.warnings.push_back(file + ": no depth in the recording: the depth branch is off");
        o.use_depth = false;
      }
      if (e.joint_states.rows() != T) m.warnings.push_back(file + " " + e.name + ": no joint states: zeros instead");
      for (int t = 0; t < T; t += frame_stride) {
        Sample s;
        s.demo = m.demos;
        s.text = text_of[text];
        for (const std::string& cam : o.cameras) {
          const RgbdFrame frame = recorded_frame(e, cam, t);
          s.images.push_back(image_tensor(frame.rgb, o.image_size).mul(255.0).round().to(torch::kUInt8));
          if (o.use_depth) {
            const SampledCloud cloud = branch.process(frame, recorded_camera(info, e, cam, t));
            s.points.push_back(points_tensor(cloud));
            s.has_depth.push_back(cloud.has_depth);
          }
        }
        const Eigen::VectorXd q =
            e.joint_states.rows() == T ? Eigen::VectorXd(e.joint_states.row(t).transpose()) : Eigen::VectorXd::Zero(7);
        const Eigen::Isometry3d X_BE = recorded_pose(e, t);
        // Recordings step at the control period, which a checkpoint's period_s is.
        const double step_s = Checkpoint{}.period_s;
        const Eigen::Vector3f v_BE =
            t > 0 ? tcp_velocity(recorded_pose(e, t - 1).translation(), X_BE.translation(), step_s, step_s)
                  : Eigen::Vector3f::Zero();
        s.proprio = proprio_features(o, X_BE, e.gripper_states.row(t).sum(), q, v_BE);
        s.target.resize(o.chunk, kActionDims);
        for (int k = 0; k < o.chunk; ++k) {
          const int r = std::min(T - 1, t + 1 + k);
          s.target.row(k) = encode_waypoint(recorded_pose(e, r), e.waypoints(r, 7)).transpose();
        }
        if (is_idle_step(e, t, o.chunk)) {
          ++idle;
          continue;
        }
        if (m.config.training.skip_rest_starts && is_rest_start(e, t, o.chunk)) {
          ++rest_starts;
          continue;
        }
        if (o.relative_actions) {
          for (int k = 0; k < o.chunk; ++k) {
            const int r = std::min(T - 1, t + 1 + k);
            s.target.row(k) =
                encode_relative_waypoint(recorded_pose(e, t), recorded_pose(e, r), e.waypoints(r, 7)).transpose();
          }
        }
        if (roi && o.use_roi) {
          if (std::optional<RoiSample> r = roi(file, e, t)) {
            s.roi = std::move(r->weights);
            s.entities_B = std::move(r->entity_positions_B);
            ++roi_steps;
            for (std::size_t i = 0; i < entities_seen.size() && i < s.entities_B.size(); ++i) {
              entities_seen[i] += s.entities_B[i] ? 1 : 0;
            }
          }
        }
        if (s.roi && (s.roi->rows() != o.static_grid || s.roi->cols() != o.static_grid)) {
          throw CoreError(file + " " + e.name + " step " + std::to_string(t) + ": ROI weights are " +
                          std::to_string(s.roi->rows()) + "x" + std::to_string(s.roi->cols()) + ", the grid is " +
                          std::to_string(o.static_grid));
        }
        m.samples.push_back(std::move(s));
      }
      ++m.demos;
      if (progress) progress(++done, total);
    }
    record["idle_steps_dropped"] = idle;
    if (m.config.training.skip_rest_starts) record["rest_starts_dropped"] = rest_starts;
    record["roi_steps"] = roi_steps;  // samples with an ROI, and of them, each entity's seen
    if (!entities_seen.empty()) record["roi_entities_seen"] = entities_seen;
  }
  // Depth switched off mid-way: drop what earlier files sampled.
  if (!o.use_depth) {
    for (Sample& s : m.samples) s.points.clear(), s.has_depth.clear();
  }
  // Validation demos: a seeded share of the demos (all of them train when there is one).
  std::vector<int> demo_ids(static_cast<std::size_t>(m.demos));
  std::iota(demo_ids.begin(), demo_ids.end(), 0);
  std::mt19937_64 split_rng(m.config.training.seed ^ 0x5eedULL);
  std::shuffle(demo_ids.begin(), demo_ids.end(), split_rng);
  const int n_val = m.demos > 1 ? static_cast<int>(std::lround(m.config.training.val_fraction * m.demos)) : 0;
  std::vector<bool> is_val(static_cast<std::size_t>(m.demos), false);
  for (int k = 0; k < n_val; ++k) is_val[static_cast<std::size_t>(demo_ids[static_cast<std::size_t>(k)])] = true;
  for (std::size_t i = 0; i < m.samples.size(); ++i) {
    (is_val[static_cast<std::size_t>(m.samples[i].demo)] ? m.val : m.train).push_back(static_cast<int>(i));
  }
  if (m.val.empty()) m.warnings.push_back("no validation demos: validation runs on the training demos");
  if (m.train.empty()) throw CoreError("no training samples");
  // Vocabulary and normalization from the training data (or the fine-tuned checkpoint's).
  auto fit_proprio = [&] {
    Eigen::MatrixXf p(static_cast<Eigen::Index>(m.train.size()), o.proprio_dims());
    for (std::size_t k = 0; k < m.train.size(); ++k) {
      p.row(static_cast<Eigen::Index>(k)) = m.samples[static_cast<std::size_t>(m.train[k])].proprio.transpose();
    }
    return Normalizer::fit(p);
  };
  if (m.parent) {
    m.tokenizer = m.parent->tokenizer;
    m.actions = m.parent->actions;
    m.proprio = m.parent->proprio;
    const Eigen::Index have = m.proprio.q01.size();
    if (have < o.proprio_dims()) {  // the velocity added (finetune_from): its range from these demos
      const Normalizer fitted = fit_proprio();
      const Eigen::Index added = o.proprio_dims() - have;
      m.proprio.q01.conservativeResize(o.proprio_dims());
      m.proprio.q99.conservativeResize(o.proprio_dims());
      m.proprio.q01.tail(added) = fitted.q01.tail(added);
      m.proprio.q99.tail(added) = fitted.q99.tail(added);
    }
  } else {
    m.tokenizer = Tokenizer::build(m.texts);
    Eigen::MatrixXf a(static_cast<Eigen::Index>(m.train.size()) * o.chunk, kActionDims);
    Eigen::Index r = 0;
    for (std::size_t k = 0; k < m.train.size(); ++k) {
      const Sample& s = m.samples[static_cast<std::size_t>(m.train[k])];
      for (int j = 0; j < o.chunk; ++j) a.row(r++) = s.target.row(j);
    }
    m.actions = Normalizer::fit(a);
    m.proprio = fit_proprio();
  }
  for (const std::string& t : m.texts) m.text_ids.push_back(ids_tensor(m.tokenizer.encode(t, o.max_text_tokens))[0]);
}

void Trainer::finetune_from(const std::string& checkpoint, int lora_rank, double lora_alpha) {
  Impl& m = *impl_;
  if (!m.samples.empty()) throw CoreError("finetune_from must come before load_data");
  // The network must be the same; how the entities are read may change (ModelOptions::same_network),
  // the velocity may be added to the proprioception, and a one-chunk head may grow into several.
  Checkpoint c = read_checkpoint_info(checkpoint);
  ModelOptions as_configured = c.model;
  const ModelOptions& wanted = m.config.model;
  as_configured.proprio_velocity = c.model.proprio_velocity || wanted.proprio_velocity;  // added, never taken away
  if (c.model.action_hypotheses == 1) as_configured.action_hypotheses = wanted.action_hypotheses;
  const bool grows = as_configured.proprio_velocity != c.model.proprio_velocity ||
                     as_configured.action_hypotheses != c.model.action_hypotheses;
  if (!as_configured.same_network(wanted)) {
    throw CoreError("'" + checkpoint + "' holds a model of architecture " + c.model.to_json().dump() +
                    ", but this one is " + wanted.to_json().dump());
  }
  if (c.lora_rank > 0) throw CoreError("'" + checkpoint + "' already has LoRA adapters: fine-tune its base instead");
  if (grows && lora_rank > 0) {
    throw CoreError("growing '" + checkpoint + "' (the velocity in its proprioception, or more chunk proposals) " +
                    "needs a full fine-tuning, not LoRA");
  }
  torch::manual_seed(m.config.training.seed);
  m.net = load_network(checkpoint, c);
  if (grows) m.net = grown_network(m.net, checkpoint, c, as_configured, m.rng);
  if (lora_rank > 0) {
    m.net->enable_lora(lora_rank, lora_alpha);
    m.net->freeze_for_lora();
    m.lora_rank = lora_rank;
    m.lora_alpha = lora_alpha;
  }
  m.parent = std::move(c);
}

bool Trainer::resume() {
  Impl& m = *impl_;
  const fs::path dir = fs::path(m.out) / "checkpoint";
  if (!fs::exists(dir / "trainer_state.json")) return false;
  const Checkpoint c = read_checkpoint_info(dir.string(), &m.config.model);
  m.net = load_network(dir.string(), c);
  m.lora_rank = c.lora_rank;
  m.lora_alpha = c.lora_alpha;
  if (m.lora_rank > 0) m.net->freeze_for_lora();
  m.make_optimizer();
  torch::load(*m.optimizer, (dir / "optimizer.pt").string());
  const auto state = nlohmann::json::parse(std::ifstream(dir / "trainer_state.json"));
  m.step = state.at("step");
  std::istringstream rng_state(state.at("rng").get<std::string>());
  rng_state >> m.rng;
  m.roi_drawn = state.at("roi_drawn");
  m.roi_enabled = state.at("roi_enabled");
  // Checkpoints from before these were kept resume with an empty history.
  m.metrics.clear();
  for (const auto& row : state.value("metrics", nlohmann::json::array())) {
    TrainMetrics r;
    r.step = row.at("step");
    r.lr = row.at("lr");
    r.train_l1 = row.at("train_l1");
    r.elapsed_s = row.at("elapsed_s");
    if (row.contains("val_l1")) {
      r.val_l1 = row.at("val_l1").get<double>();
      r.val_position_cm = row.at("val_position_cm").get<double>();
      r.val_gripper_accuracy = row.at("val_gripper_accuracy").get<double>();
    }
    m.metrics.push_back(r);
  }
  m.loss_sum = state.value("loss_sum", 0.0);
  m.loss_n = state.value("loss_n", 0);
  m.elapsed_before_s = state.value("elapsed_s", 0.0);
  // The vocabulary and normalization the weights were trained with.
  m.tokenizer = c.tokenizer;
  m.actions = c.actions;
  m.proprio = c.proprio;
  m.text_ids.clear();
  for (const std::string& text : m.texts) {
    m.text_ids.push_back(ids_tensor(m.tokenizer.encode(text, m.config.model.max_text_tokens))[0]);
  }
  return true;
}

TrainSummary Trainer::run(const std::function<void(const TrainMetrics&, int)>& progress) {
  Impl& m = *impl_;
  const TrainingOptions& t = m.config.training;
  if (m.samples.empty()) throw CoreError("no data: call load_data first");
  torch::set_num_threads(t.threads);
  if (!m.net) {
    torch::manual_seed(t.seed);
    m.net = CavlaNet(m.config.model, static_cast<std::int64_t>(m.tokenizer.size()));
  }
  if (!m.optimizer) m.make_optimizer();
  m.net->train();
  fs::create_directories(m.out);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return m.elapsed_before_s + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::uniform_int_distribution<std::size_t> pick(0, m.train.size() - 1);
  std::vector<torch::Tensor> trainable;
  for (const auto& p : m.net->parameters(true)) {
    if (p.requires_grad()) trainable.push_back(p);
  }
  while (m.step < t.steps) {
    const double lr = m.lr_at(m.step);
    for (auto& group : m.optimizer->param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    std::vector<int> idx;
    for (int k = 0; k < t.batch; ++k) idx.push_back(m.train[pick(m.rng)]);
    auto [batch, target] = m.batch(idx, true);
    m.optimizer->zero_grad();
    // train_l1 is the L1 of the chunk the network would take, whatever it trains on.
    torch::Tensor loss, taken_l1;
    if (m.config.model.action_hypotheses == 1) {
      loss = taken_l1 = action_l1(m.net->forward(batch), target).mean();
    } else {
      const ActionHypotheses h = m.net->forward_hypotheses(batch);
      loss = hypotheses_loss(h, target).mean();
      taken_l1 = action_l1(h.chosen().detach(), target).mean();
    }
    loss.backward();
    if (t.grad_clip > 0.0) torch::nn::utils::clip_grad_norm_(trainable, t.grad_clip);
    m.optimizer->step();
    ++m.step;
    m.loss_sum += taken_l1.item<double>();
    ++m.loss_n;
    TrainMetrics row;
    row.step = m.step;
    row.lr = lr;
    row.train_l1 = m.loss_sum / m.loss_n;
    row.elapsed_s = elapsed();
    const bool last = m.step == t.steps;
    if (m.step % t.validate_every == 0 || last) {
      const TrainMetrics v = m.validate(last);
      row.val_l1 = v.val_l1;
      row.val_position_cm = v.val_position_cm;
      row.val_gripper_accuracy = v.val_gripper_accuracy;
      m.metrics.push_back(row);
      m.write_metrics_csv();
      m.loss_sum = 0.0;
      m.loss_n = 0;
    }
    if (m.step % t.checkpoint_every == 0 || last) m.save((fs::path(m.out) / "checkpoint").string(), elapsed());
    if (progress) progress(row, t.steps);
  }
  TrainSummary s;
  s.steps = m.step;
  s.train_samples = static_cast<int>(m.train.size());
  s.val_samples = static_cast<int>(m.val.size());
  s.demos = m.demos;
  s.metrics = m.metrics;
  s.checkpoint = (fs::path(m.out) / "checkpoint").string();
  s.wall_s = elapsed();
  s.parameters = m.net->parameter_count();
  s.warnings = m.warnings;
  return s;
}

}  // namespace cavla
