#include "cavla_core/policy.hpp"

#include <cavla_depth/processing.hpp>
#include <filesystem>
#include <fstream>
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
  const nlohmann::json j = {{"format", kCheckpointFormat},
                            {"version", kCheckpointVersion},
                            {"model", c.model.to_json()},
                            {"tokenizer", c.tokenizer.to_json()},
                            {"action_normalizer", c.actions.to_json()},
                            {"proprio_normalizer", c.proprio.to_json()},
                            {"period_s", c.period_s},
                            {"lora", {{"rank", c.lora_rank}, {"alpha", c.lora_alpha}}},
                            {"parameters", net->parameter_count()},
                            {"training", c.training}};
  // Written to temporaries and renamed, so that a crash never leaves half a checkpoint.
  const fs::path d(dir);
  save_tensors((d / "weights.pt.tmp").string(), named_state(net, false));
  fs::rename(d / "weights.pt.tmp", d / "weights.pt");
  if (c.lora_rank > 0) {
    save_tensors((d / "adapters.pt.tmp").string(), named_state(net, true));
    fs::rename(d / "adapters.pt.tmp", d / "adapters.pt");
  } else {
    fs::remove(d / "adapters.pt");
  }
  std::ofstream(d / "depth.yaml") << depth_yaml;
  std::ofstream(d / "model.json.tmp") << j.dump(2) << "\n";
  fs::rename(d / "model.json.tmp", d / "model.json");
}

Checkpoint read_checkpoint_info(const std::string& dir, const ModelOptions* expected) {
  const fs::path path = fs::path(dir) / "model.json";
  if (!fs::is_regular_file(path)) throw CoreError("'" + dir + "' is not a checkpoint: no model.json");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(std::ifstream(path));
  } catch (const std::exception& e) {
    throw CoreError("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  const std::string format = j.value("format", std::string("(none)"));
  const int version = j.value("version", -1);
  if (format != kCheckpointFormat || version != kCheckpointVersion) {
    throw CoreError("'" + dir + "' is a checkpoint of format '" + format + "' version " + std::to_string(version) +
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
    throw CoreError("'" + path.string() + "': " + e.what());
  }
  if (expected != nullptr && !(c.model == *expected)) {
    throw CoreError("'" + dir + "' holds a model of architecture " + c.model.to_json().dump() + ", but this one is " +
                    expected->to_json().dump());
  }
  return c;
}

CavlaNet load_network(const std::string& dir, const Checkpoint& c) {
  CavlaNet net(c.model, static_cast<std::int64_t>(c.tokenizer.size()));
  if (c.lora_rank > 0) net->enable_lora(c.lora_rank, c.lora_alpha);
  load_tensors((fs::path(dir) / "weights.pt").string(), named_state(net, false));
  if (c.lora_rank > 0) load_tensors((fs::path(dir) / "adapters.pt").string(), named_state(net, true));
  return net;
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
  CavlaNet net{nullptr};
  std::unique_ptr<DepthBranch> depth;
  std::string text;            // the text encoded last
  torch::Tensor text_tokens;   // its ids, 1 x L
  torch::Tensor text_encoded;  // 1 x L x D
};

CavlaPolicy::CavlaPolicy() : impl_(std::make_unique<Impl>()) {}
CavlaPolicy::~CavlaPolicy() = default;
CavlaPolicy::CavlaPolicy(CavlaPolicy&&) noexcept = default;
CavlaPolicy& CavlaPolicy::operator=(CavlaPolicy&&) noexcept = default;

CavlaPolicy CavlaPolicy::load(const std::string& dir, bool merge_lora) {
  CavlaPolicy p;
  Impl& m = *p.impl_;
  m.checkpoint = read_checkpoint_info(dir);
  m.net = load_network(dir, m.checkpoint);
  if (merge_lora && m.checkpoint.lora_rank > 0) m.net->merge_lora();
  m.net->eval();
  if (m.checkpoint.model.use_depth) {
    DepthConfig depth = DepthConfig::load((fs::path(dir) / "depth.yaml").string());
    depth.num_points = m.checkpoint.model.depth_points;
    m.depth = std::make_unique<DepthBranch>(depth);
  }
  m.info = CheckpointInfo{kCheckpointFormat, kCheckpointVersion, m.checkpoint.model, m.net->parameter_count(),
                          m.checkpoint.training};
  return p;
}

CavlaPolicy CavlaPolicy::untrained(const ModelOptions& model, const std::string& depth_config_path,
                                   const std::vector<std::string>& texts, std::uint64_t seed) {
  CavlaPolicy p;
  Impl& m = *p.impl_;
  m.checkpoint.model = model;
  m.checkpoint.tokenizer = Tokenizer::build(texts);
  // Unit normalization: the raw numbers pass through as they are.
  m.checkpoint.actions.q01 = -Eigen::VectorXf::Ones(kActionDims);
  m.checkpoint.actions.q99 = Eigen::VectorXf::Ones(kActionDims);
  m.checkpoint.proprio.q01 = -Eigen::VectorXf::Ones(kProprioDims);
  m.checkpoint.proprio.q99 = Eigen::VectorXf::Ones(kProprioDims);
  torch::manual_seed(seed);
  m.net = CavlaNet(model, static_cast<std::int64_t>(m.checkpoint.tokenizer.size()));
  m.net->eval();
  if (model.use_depth) {
    DepthConfig depth = DepthConfig::load(depth_config_path);
    depth.num_points = model.depth_points;
    m.depth = std::make_unique<DepthBranch>(depth);
  }
  m.info = CheckpointInfo{kCheckpointFormat, kCheckpointVersion, model, m.net->parameter_count(),
                          nlohmann::json{{"untrained", true}}};
  return p;
}

const CheckpointInfo& CavlaPolicy::info() const { return impl_->info; }

void CavlaPolicy::set_threads(int threads) {
  if (threads < 1) throw CoreError("threads must be >= 1, got " + std::to_string(threads));
  torch::set_num_threads(threads);
}

void CavlaPolicy::set_task(const TaskContext& task) {
  Impl& m = *impl_;
  const std::string text = policy_text(task.instruction, task.narrative, m.checkpoint.model.use_cot);
  if (text == m.text && m.text_encoded.defined()) return;
  torch::NoGradGuard no_grad;
  m.text = text;
  m.text_tokens = ids_tensor(m.checkpoint.tokenizer.encode(text, m.checkpoint.model.max_text_tokens));
  m.text_encoded = m.net->encode_text(m.text_tokens);
}

ActionChunk CavlaPolicy::act(const PolicyInput& input, const TaskContext& task) {
  Impl& m = *impl_;
  const ModelOptions& o = m.checkpoint.model;
  set_task(task);
  torch::NoGradGuard no_grad;
  PolicyBatch batch;
  std::vector<bool> has_depth;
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
      const SampledCloud s = m.depth->process(f->second, c->second);
      batch.points[cam] = points_tensor(s).unsqueeze(0);
      has_depth.push_back(s.has_depth);
    }
  }
  if (o.use_depth) batch.has_depth = bools_tensor(has_depth).unsqueeze(0);
  const Eigen::VectorXf proprio =
      m.checkpoint.proprio.normalize(encode_proprio(input.robot.X_BE, input.robot.gripper_width_m, input.robot.q));
  batch.proprio = vector_tensor(proprio).unsqueeze(0);
  batch.text = m.text_tokens;
  if (task.roi_weights) {
    if (task.roi_weights->rows() != o.static_grid || task.roi_weights->cols() != o.static_grid) {
      throw CoreError("the ROI weights are " + std::to_string(task.roi_weights->rows()) + "x" +
                      std::to_string(task.roi_weights->cols()) + ", the model's patch grid is " +
                      std::to_string(o.static_grid) + "x" + std::to_string(o.static_grid));
    }
    batch.roi_weights = grid_tensor(*task.roi_weights).unsqueeze(0);
  }
  const torch::Tensor out = m.net->forward_encoded(batch, m.text_encoded)[0].contiguous();  // K x 10
  ActionChunk chunk;
  chunk.period_s = m.checkpoint.period_s;
  for (int k = 0; k < o.chunk; ++k) {
    Eigen::VectorXf a(kActionDims);
    std::memcpy(a.data(), out[k].data_ptr<float>(), sizeof(float) * kActionDims);
    chunk.waypoints.push_back(decode_waypoint(m.checkpoint.actions.denormalize(a), (k + 1) * chunk.period_s));
  }
  return chunk;
}

}  // namespace cavla
