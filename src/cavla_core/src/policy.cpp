#include "cavla_core/policy.hpp"

#include <torch/csrc/jit/frontend/tracer.h>
#include <torch/script.h>

#include <algorithm>
#include <cavla_depth/processing.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "checkpoint.hpp"
#include "tensors.hpp"

namespace fs = std::filesystem;

namespace cavla {

namespace core_detail {

std::vector<std::pair<std::string, torch::Tensor>> named_state(CavlaNet& net, bool adapters) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : net->named_parameters(true)) {
    if ((p.key().find("lora_") != std::string::npos) == adapters) out.emplace_back(p.key(), p.value());
  }
  if (!adapters) {
    for (const auto& b : net->named_buffers(true)) out.emplace_back(b.key(), b.value());
  }
  return out;
}

void save_tensors(const std::string& path, const std::vector<std::pair<std::string, torch::Tensor>>& tensors) {
  torch::serialize::OutputArchive archive;
  for (const auto& [name, t] : tensors) archive.write(name, t.detach());
  archive.save_to(path);
}

void load_tensors(const std::string& path, const std::vector<std::pair<std::string, torch::Tensor>>& into) {
  if (!fs::is_regular_file(path)) throw CoreError("checkpoint file '" + path + "' is missing");
  torch::serialize::InputArchive archive;
  archive.load_from(path);
  torch::NoGradGuard no_grad;
  for (const auto& [name, t] : into) {
    torch::Tensor stored;
    if (!archive.try_read(name, stored)) throw CoreError("'" + path + "' has no tensor '" + name + "'");
    if (stored.sizes() != t.sizes()) {
      std::ostringstream m;
      m << "'" << path << "': tensor '" << name << "' is " << stored.sizes() << ", the model's is " << t.sizes();
      throw CoreError(m.str());
    }
    t.copy_(stored);
  }
}

void save_checkpoint(const std::string& dir, CavlaNet& net, const Checkpoint& c, const std::string& depth_yaml) {
  fs::create_directories(dir);
  const nlohmann::json j = checkpoint_json(net, c);
  // Written to temporaries and renamed, so that a crash never leaves half a checkpoint.
  const fs::path d(dir);
  std::error_code ec;
  save_tensors((d / "weights.pt.tmp").string(), named_state(net, false));
  fs::rename(d / "weights.pt.tmp", d / "weights.pt");
  if (c.lora_rank > 0) {
    save_tensors((d / "adapters.pt.tmp").string(), named_state(net, true));
    fs::rename(d / "adapters.pt.tmp", d / "adapters.pt");
  } else {
    fs::remove(d / "adapters.pt");
  }
  std::ofstream(d / "depth.yaml") << depth_yaml;
  // The TorchScript encoder's module (its weights are in weights.pt with the rest).
  if (!c.model.vision_encoder.empty() && !fs::equivalent(c.model.vision_encoder, d / kVisionEncoderFile, ec)) {
    fs::copy_file(c.model.vision_encoder, d / kVisionEncoderFile, fs::copy_options::overwrite_existing);
  }
  std::ofstream(d / "model.json.tmp") << j.dump(2) << "\n";
  fs::rename(d / "model.json.tmp", d / "model.json");
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CoreError("cannot read '" + path + "'");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

nlohmann::json checkpoint_json(const CavlaNet& net, const Checkpoint& c) {
  return {{"format", kCheckpointFormat},
          {"version", kCheckpointVersion},
          {"model", c.model.to_json()},
          {"tokenizer", c.tokenizer.to_json()},
          {"action_normalizer", c.actions.to_json()},
          {"proprio_normalizer", c.proprio.to_json()},
          {"period_s", c.period_s},
          {"lora", {{"rank", c.lora_rank}, {"alpha", c.lora_alpha}}},
          {"parameters", net->parameter_count()},
          {"training", c.training}};
}

Checkpoint parse_checkpoint(const std::string& text, const std::string& where, const ModelOptions* expected) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw CoreError("'" + where + "': model.json is not valid JSON: " + e.what());
  }
  const std::string format = j.value("format", std::string("(none)"));
  const int version = j.value("version", -1);
  if (format != kCheckpointFormat || version != kCheckpointVersion) {
    throw CoreError("'" + where + "' is a checkpoint of format '" + format + "' version " + std::to_string(version) +
                    "; this build reads format '" + kCheckpointFormat + "' version " +
                    std::to_string(kCheckpointVersion));
  }
  Checkpoint c;
  try {
    c.model = ModelOptions::from_json(j.at("model"));
    c.tokenizer = Tokenizer::from_json(j.at("tokenizer"));
    c.actions = Normalizer::from_json(j.at("action_normalizer"));
    c.proprio = Normalizer::from_json(j.at("proprio_normalizer"));
    c.period_s = j.at("period_s");
    c.lora_rank = j.at("lora").at("rank");
    c.lora_alpha = j.at("lora").at("alpha");
    c.training = j.value("training", nlohmann::json::object());
  } catch (const nlohmann::json::exception& e) {
    throw CoreError("'" + where + "': model.json: " + e.what());
  }
  if (expected != nullptr && !(c.model == *expected)) {
    throw CoreError("'" + where + "' holds a model of architecture " + c.model.to_json().dump() + ", but this one is " +
                    expected->to_json().dump());
  }
  return c;
}

Checkpoint read_checkpoint_info(const std::string& dir, const ModelOptions* expected) {
  const fs::path path = fs::path(dir) / "model.json";
  if (!fs::is_regular_file(path)) throw CoreError("'" + dir + "' is not a checkpoint: no model.json");
  return parse_checkpoint(read_text(path.string()), dir, expected);
}

CavlaNet load_network(const std::string& dir, const Checkpoint& c) {
  ModelOptions model = c.model;
  if (!model.vision_encoder.empty()) model.vision_encoder = (fs::path(dir) / kVisionEncoderFile).string();
  CavlaNet net(model, static_cast<std::int64_t>(c.tokenizer.size()));
  if (c.lora_rank > 0) net->enable_lora(c.lora_rank, c.lora_alpha);
  load_tensors((fs::path(dir) / "weights.pt").string(), named_state(net, false));
  if (c.lora_rank > 0) load_tensors((fs::path(dir) / "adapters.pt").string(), named_state(net, true));
  return net;
}

/// The exported module's arguments, in order: each camera's image (1 x 3 x S x S); with depth,
/// each camera's points (1 x N x 3) and has_depth (1 x cameras); proprio (1 x ModelOptions::proprio_dims); text
/// (1 x L); roi_weights (1 x G x G) and roi_enabled (1). A step without ROI passes a full mask
/// with roi_enabled false, which Pool(v, M) reads as no ROI (w = 1). With roi_entities, last,
/// the entities (1 x E x kEntityDims).

std::vector<std::string> traced_argument_names(const ModelOptions& o) {
  std::vector<std::string> names;
  for (const auto& cam : o.cameras) names.push_back("image_" + cam);
  if (o.use_depth) {
    for (const auto& cam : o.cameras) names.push_back("points_" + cam);
    names.emplace_back("has_depth");
  }
  for (const char* n : {"proprio", "text", "roi_weights", "roi_enabled"}) names.emplace_back(n);
  if (o.reads_entities()) names.emplace_back("roi_entities");
  return names;
}

std::vector<torch::jit::IValue> traced_arguments(const ModelOptions& o, const PolicyBatch& b) {
  std::vector<torch::jit::IValue> in;
  for (const auto& cam : o.cameras) in.emplace_back(b.images.at(cam));
  if (o.use_depth) {
    for (const auto& cam : o.cameras) in.emplace_back(b.points.at(cam));
    in.emplace_back(b.has_depth);
  }
  in.emplace_back(b.proprio);
  in.emplace_back(b.text);
  const auto B = b.proprio.size(0);
  in.emplace_back(b.roi_weights.defined() ? b.roi_weights : torch::ones({B, o.static_grid, o.static_grid}));
  in.emplace_back(b.roi_enabled.defined() ? b.roi_enabled
                                          : torch::full({B}, b.roi_weights.defined(), torch::dtype(torch::kBool)));
  if (o.reads_entities()) {
    in.emplace_back(b.entities.defined() ? b.entities : torch::zeros({B, o.roi_entities, kEntityDims}));
  }
  return in;
}

PolicyBatch batch_of_arguments(const ModelOptions& o, const std::vector<torch::jit::IValue>& in) {
  PolicyBatch b;
  std::size_t i = 0;
  for (const auto& cam : o.cameras) b.images[cam] = in.at(i++).toTensor();
  if (o.use_depth) {
    for (const auto& cam : o.cameras) b.points[cam] = in.at(i++).toTensor();
    b.has_depth = in.at(i++).toTensor();
  }
  b.proprio = in.at(i++).toTensor();
  b.text = in.at(i++).toTensor();
  b.roi_weights = in.at(i++).toTensor();
  b.roi_enabled = in.at(i++).toTensor();
  if (o.reads_entities()) b.entities = in.at(i++).toTensor();
  return b;
}

/// `net` traced at batch 1 into a TorchScript module whose parameters are net's own tensors
/// ("." in their names becomes "_"). Tracing records the ops one forward pass runs; the
/// network has no data-dependent branch, so the graph is the network for any input of these
/// shapes.
torch::jit::Module trace_network(CavlaNet& net, const ModelOptions& o, std::int64_t text_length) {
  torch::jit::Module module(c10::QualifiedName("__torch__.cavla.CavlaPolicy"));
  auto flat = [](std::string name) {
    std::replace(name.begin(), name.end(), '.', '_');
    return name;
  };
  for (const auto& p : net->named_parameters(true)) module.register_parameter(flat(p.key()), p.value(), false);
  for (const auto& b : net->named_buffers(true)) module.register_buffer(flat(b.key()), b.value());
  PolicyBatch example;
  const std::int64_t S = o.image_size;
  for (const auto& cam : o.cameras) {
    example.images[cam] = torch::rand({1, 3, S, S});
    if (o.use_depth) example.points[cam] = torch::rand({1, o.depth_points, 3});
  }
  if (o.use_depth) example.has_depth = torch::ones({1, static_cast<std::int64_t>(o.cameras.size())}, torch::kBool);
  example.proprio = torch::zeros({1, o.proprio_dims()});
  example.text = torch::full({1, text_length}, Tokenizer::kPad, torch::kInt64);
  example.text.index_put_({0, 0}, Tokenizer::kCls);
  example.roi_weights = torch::rand({1, o.static_grid, o.static_grid});
  example.roi_enabled = torch::ones({1}, torch::kBool);
  if (o.reads_entities()) example.entities = torch::rand({1, o.roi_entities, kEntityDims});
  torch::NoGradGuard no_grad;
  const auto traced = torch::jit::tracer::trace(
      traced_arguments(o, example),
      [&](torch::jit::Stack in) -> torch::jit::Stack {
        return {net->forward(batch_of_arguments(o, in), /*lean=*/true)};
      },
      [](const torch::autograd::Variable&) { return std::string(); }, /*strict=*/true, /*force_outplace=*/false,
      &module, traced_argument_names(o));
  auto* function = module._ivalue()->compilation_unit()->create_function(
      c10::QualifiedName(*module.type()->name(), "forward"), traced.first->graph);
  module.type()->addMethod(function);
  return module;
}

}  // namespace core_detail

using namespace core_detail;

PolicyInput recorded_input(const EpisodeFileInfo& info, const Episode& e, const std::vector<std::string>& cameras,
                           int step) {
  if (e.joint_states.rows() != e.length()) throw CoreError(e.name + ": no joint states to act from");
  PolicyInput in;
  for (const std::string& cam : cameras) {
    in.frames[cam] = recorded_frame(e, cam, step);
    in.cameras[cam] = recorded_camera(info, e, cam, step);
  }
  in.robot.q = e.joint_states.row(step).transpose();
  in.robot.X_BE = recorded_pose(e, step);
  in.robot.gripper_width_m = e.gripper_states.row(step).sum();
  return in;
}

struct CavlaPolicy::Impl {
  Checkpoint checkpoint;
  CheckpointInfo info;
  CavlaNet net{nullptr};                       // the network, or
  std::optional<torch::jit::Module> scripted;  // its TorchScript export
  std::string depth_yaml;
  std::mutex mutex;  // one act at a time, from any thread
  ActTimes times;
  std::unique_ptr<DepthBranch> depth;
  std::optional<std::pair<double, Eigen::Vector3d>> last_tcp;  // stamp_s and p_BE of the last act
  std::string text;                                            // the text encoded last
  torch::Tensor text_tokens;                                   // its ids, 1 x L
  torch::Tensor text_encoded;                                  // 1 x L x D
};

CavlaPolicy::CavlaPolicy() : impl_(std::make_unique<Impl>()) {}
CavlaPolicy::~CavlaPolicy() = default;
CavlaPolicy::CavlaPolicy(CavlaPolicy&&) noexcept = default;
CavlaPolicy& CavlaPolicy::operator=(CavlaPolicy&&) noexcept = default;

CavlaPolicy CavlaPolicy::load(const std::string& dir, bool merge_lora) {
  if (fs::is_regular_file(dir)) return load_torchscript(dir);
  CavlaPolicy p;
  Impl& m = *p.impl_;
  m.checkpoint = read_checkpoint_info(dir);
  m.net = load_network(dir, m.checkpoint);
  if (merge_lora && m.checkpoint.lora_rank > 0) m.net->merge_lora();
  m.net->eval();
  m.depth_yaml = read_text((fs::path(dir) / "depth.yaml").string());
  p.finish_loading((fs::path(dir) / "depth.yaml").string(), m.net->parameter_count());
  return p;
}

CavlaPolicy CavlaPolicy::load_torchscript(const std::string& file) {
  CavlaPolicy p;
  Impl& m = *p.impl_;
  torch::jit::ExtraFilesMap extra{{"model.json", ""}, {"depth.yaml", ""}};
  try {
    m.scripted = torch::jit::load(file, c10::nullopt, extra);
  } catch (const c10::Error& e) {
    const std::string what = e.what();
    throw CoreError("'" + file +
                    "' is neither a checkpoint directory nor a TorchScript file: " + what.substr(0, what.find('\n')));
  }
  if (extra.at("model.json").empty()) {
    throw CoreError("'" + file + "' is a TorchScript module but not a cavla policy export: it has no model.json");
  }
  m.checkpoint = parse_checkpoint(extra.at("model.json"), file);
  m.scripted->eval();
  m.depth_yaml = extra.at("depth.yaml");
  std::int64_t parameters = 0;
  for (const auto& t : m.scripted->parameters()) parameters += t.numel();
  p.finish_loading(file + ":depth.yaml", parameters);
  return p;
}

void CavlaPolicy::finish_loading(const std::string& depth_source, std::int64_t parameters) {
  Impl& m = *impl_;
  if (m.checkpoint.model.use_depth) {
    DepthConfig depth = DepthConfig::parse(m.depth_yaml, depth_source);
    depth.num_points = m.checkpoint.model.depth_points;
    m.depth = std::make_unique<DepthBranch>(depth);
  }
  m.info = CheckpointInfo{kCheckpointFormat, kCheckpointVersion, m.checkpoint.model, parameters, m.checkpoint.training};
}

void CavlaPolicy::export_torchscript(const std::string& file) {
  Impl& m = *impl_;
  if (m.scripted) throw CoreError("this policy was loaded from TorchScript: export from its checkpoint directory");
  torch::jit::Module module = trace_network(m.net, m.checkpoint.model, m.checkpoint.model.max_text_tokens);
  const torch::jit::ExtraFilesMap extra{{"model.json", checkpoint_json(m.net, m.checkpoint).dump(2)},
                                        {"depth.yaml", m.depth_yaml}};
  const fs::path tmp = file + ".tmp";
  module.save(tmp.string(), extra);
  fs::rename(tmp, file);
}

bool CavlaPolicy::is_torchscript() const { return impl_->scripted.has_value(); }

CavlaPolicy CavlaPolicy::untrained(const ModelOptions& model, const std::string& depth_config_path,
                                   const std::vector<std::string>& texts, std::uint64_t seed) {
  CavlaPolicy p;
  Impl& m = *p.impl_;
  m.checkpoint.model = model;
  m.checkpoint.tokenizer = Tokenizer::build(texts);
  // Unit normalization: the raw numbers pass through as they are.
  m.checkpoint.actions.q01 = -Eigen::VectorXf::Ones(kActionDims);
  m.checkpoint.actions.q99 = Eigen::VectorXf::Ones(kActionDims);
  m.checkpoint.proprio.q01 = -Eigen::VectorXf::Ones(model.proprio_dims());
  m.checkpoint.proprio.q99 = Eigen::VectorXf::Ones(model.proprio_dims());
  m.checkpoint.training = {{"untrained", true}};
  torch::manual_seed(seed);
  m.net = CavlaNet(model, static_cast<std::int64_t>(m.checkpoint.tokenizer.size()));
  m.net->eval();
  m.depth_yaml = read_text(depth_config_path);
  p.finish_loading(depth_config_path, m.net->parameter_count());
  return p;
}

const CheckpointInfo& CavlaPolicy::info() const { return impl_->info; }

ActTimes CavlaPolicy::last_times() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->times;
}

void CavlaPolicy::set_threads(int threads) {
  if (threads < 1) throw CoreError("threads must be >= 1, got " + std::to_string(threads));
  torch::set_num_threads(threads);
}

void CavlaPolicy::set_task(const TaskContext& task) {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  encode_task(task);
}

void CavlaPolicy::encode_task(const TaskContext& task) {
  Impl& m = *impl_;
  const std::string text = policy_text(task.instruction, task.narrative, m.checkpoint.model.use_cot);
  if (text == m.text && m.text_encoded.defined()) return;
  c10::InferenceMode inference;  // no autograd bookkeeping at all (lighter than NoGradGuard)
  m.text = text;
  std::vector<std::int64_t> ids = m.checkpoint.tokenizer.encode(text, m.checkpoint.model.max_text_tokens);
  // The padding is hidden from attention in every block: without it the actions are the same,
  // for fewer tokens in every block. The export's graph is traced at the full length.
  if (!m.scripted) {
    while (ids.size() > 1 && ids.back() == Tokenizer::kPad) ids.pop_back();
  }
  m.text_tokens = ids_tensor(ids);
  // The TorchScript export encodes the text in its forward pass.
  m.text_encoded = m.scripted ? m.text_tokens : m.net->encode_text(m.text_tokens);
}

ActionChunk CavlaPolicy::act(const PolicyInput& input, const TaskContext& task) {
  Impl& m = *impl_;
  const ModelOptions& o = m.checkpoint.model;
  const std::lock_guard<std::mutex> lock(m.mutex);
  encode_task(task);
  c10::InferenceMode inference;
  PolicyBatch batch;
  std::vector<bool> has_depth;
  using clock = std::chrono::steady_clock;
  clock::duration depth_time{0};
  for (const std::string& cam : o.cameras) {
    const auto f = input.frames.find(cam);
    if (f == input.frames.end()) {
      std::string have;
      for (const auto& [n, x] : input.frames) have += (have.empty() ? "" : ", ") + n;
      throw CoreError("the observation has no frame of camera '" + cam +
                      "' (it has: " + (have.empty() ? "none" : have) + ")");
    }
    batch.images[cam] = image_tensor(f->second.rgb, o.image_size).unsqueeze(0);
    if (o.use_depth) {
      const auto c = input.cameras.find(cam);
      if (c == input.cameras.end()) throw CoreError("the observation has no camera model of '" + cam + "'");
      const auto t0 = clock::now();
      const SampledCloud s = m.depth->process(f->second, c->second);
      depth_time += clock::now() - t0;
      batch.points[cam] = points_tensor(s).unsqueeze(0);
      has_depth.push_back(s.has_depth);
    }
  }
  if (o.use_depth) batch.has_depth = bools_tensor(has_depth).unsqueeze(0);
  // The velocity from this policy's own previous act, as training takes it from the step before.
  Eigen::Vector3f v_BE = Eigen::Vector3f::Zero();
  if (m.last_tcp) {
    v_BE = tcp_velocity(m.last_tcp->second, input.robot.X_BE.translation(), input.robot.stamp_s - m.last_tcp->first,
                        m.checkpoint.period_s);
  }
  m.last_tcp = std::make_pair(input.robot.stamp_s, Eigen::Vector3d(input.robot.X_BE.translation()));
  const Eigen::VectorXf proprio = m.checkpoint.proprio.normalize(
      proprio_features(o, input.robot.X_BE, input.robot.gripper_width_m, input.robot.q, v_BE));
  batch.proprio = vector_tensor(proprio).unsqueeze(0);
  batch.text = m.text_tokens;
  if (task.roi_weights) {
    if (task.roi_weights->rows() != o.static_grid || task.roi_weights->cols() != o.static_grid) {
      throw CoreError("the ROI weights are " + std::to_string(task.roi_weights->rows()) + "x" +
                      std::to_string(task.roi_weights->cols()) + ", the model's patch grid is " +
                      std::to_string(o.static_grid) + "x" + std::to_string(o.static_grid));
    }
    batch.roi_weights = grid_tensor(*task.roi_weights).unsqueeze(0);
    if (o.reads_entities()) {
      batch.entities =
          entities_tensor(task.entity_positions_B, input.robot.X_BE.translation().cast<float>(), o.roi_entities)
              .unsqueeze(0);
    }
  }
  const auto t_network = clock::now();
  const torch::Tensor out = (m.scripted ? m.scripted->forward(traced_arguments(o, batch)).toTensor()
                                        : m.net->forward_encoded(batch, m.text_encoded, /*lean=*/true))[0]
                                .contiguous();  // K x 10
  ActionChunk chunk;
  chunk.period_s = m.checkpoint.period_s;
  for (int k = 0; k < o.chunk; ++k) {
    Eigen::VectorXf a(kActionDims);
    std::memcpy(a.data(), out[k].data_ptr<float>(), sizeof(float) * kActionDims);
    a = m.checkpoint.actions.denormalize(a);
    const double t_s = (k + 1) * chunk.period_s;
    chunk.waypoints.push_back(o.relative_actions ? decode_relative_waypoint(input.robot.X_BE, a, t_s)
                                                 : decode_waypoint(a, t_s));
  }
  m.times.depth_ms = std::chrono::duration<double, std::milli>(depth_time).count();
  m.times.network_ms = std::chrono::duration<double, std::milli>(clock::now() - t_network).count();
  return chunk;
}

}  // namespace cavla
