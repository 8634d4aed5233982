#include "cavla_core/model.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace cavla {

// --- LoRA -----------------------------------------------------------------------------------

LoraLinearImpl::LoraLinearImpl(std::int64_t in, std::int64_t out) : in_(in), out_(out) {
  base = register_module("base", torch::nn::Linear(in, out));
  torch::nn::init::normal_(base->weight, 0.0, 0.02);
  torch::nn::init::zeros_(base->bias);
}

torch::Tensor LoraLinearImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = base(x);
  if (rank_ > 0) y = y + scale_ * torch::nn::functional::linear(torch::nn::functional::linear(x, lora_a), lora_b);
  return y;
}

void LoraLinearImpl::enable_lora(std::int64_t rank, double alpha) {
  if (rank < 1) throw CoreError("LoRA rank must be >= 1, got " + std::to_string(rank));
  if (rank_ > 0) throw CoreError("LoRA adapters are already enabled");
  rank_ = rank;
  scale_ = alpha / static_cast<double>(rank);
  lora_a = register_parameter("lora_a", torch::randn({rank, in_}) / std::sqrt(static_cast<double>(in_)));
  lora_b = register_parameter("lora_b", torch::zeros({out_, rank}));
}

void LoraLinearImpl::merge() {
  if (rank_ == 0) return;
  torch::NoGradGuard no_grad;
  base->weight.add_(scale_ * torch::matmul(lora_b, lora_a));
  // The adapters leave the module: a merged model has the base's parameters only.
  parameters_.erase("lora_a");
  parameters_.erase("lora_b");
  lora_a = lora_b = torch::Tensor();
  rank_ = 0;
}

// --- Transformer ----------------------------------------------------------------------------

TransformerBlockImpl::TransformerBlockImpl(std::int64_t width, std::int64_t heads, std::int64_t ffn) : heads_(heads) {
  ln1_ = register_module("ln1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})));
  ln2_ = register_module("ln2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width})));
  qkv_ = register_module("qkv", LoraLinear(width, 3 * width));
  out_ = register_module("out", LoraLinear(width, width));
  ff1_ = register_module("ff1", LoraLinear(width, ffn));
  ff2_ = register_module("ff2", LoraLinear(ffn, width));
}

torch::Tensor TransformerBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& pad, std::int64_t query_rows) {
  const auto B = x.size(0), T = x.size(1), D = x.size(2), dh = D / heads_;
  if (query_rows < 0 || query_rows > T) {
    throw CoreError("query_rows must be in [0, " + std::to_string(T) + "], got " + std::to_string(query_rows));
  }
  const auto Q = query_rows > 0 ? query_rows : T;
  const torch::Tensor qkv = qkv_(ln1_(x)).view({B, T, 3, heads_, dh}).permute({2, 0, 3, 1, 4});
  const torch::Tensor queries = Q == T ? qkv[0] : qkv[0].slice(2, T - Q, T);  // B x heads x Q x dh
  torch::Tensor scores = torch::matmul(queries, qkv[1].transpose(-2, -1)) / std::sqrt(static_cast<double>(dh));
  if (pad.defined()) scores = scores.masked_fill(pad.view({B, 1, 1, T}), -std::numeric_limits<float>::infinity());
  const torch::Tensor attended = torch::matmul(torch::softmax(scores, -1), qkv[2]).transpose(1, 2).reshape({B, Q, D});
  const torch::Tensor h = (Q == T ? x : x.slice(1, T - Q, T)) + out_(attended);
  return h + ff2_(torch::gelu(ff1_(ln2_(h))));
}

// --- Vision ---------------------------------------------------------------------------------

namespace {

std::int64_t groups_for(std::int64_t channels) { return std::gcd<std::int64_t>(8, channels); }

torch::nn::Conv2d conv(std::int64_t in, std::int64_t out, std::int64_t k, std::int64_t stride) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(k / 2).bias(false));
}

/// Two 3x3 convolutions with a strided 1x1 shortcut.
class ResidualStageImpl : public torch::nn::Module {
 public:
  ResidualStageImpl(std::int64_t in, std::int64_t out) {
    c1_ = register_module("c1", conv(in, out, 3, 2));
    c2_ = register_module("c2", conv(out, out, 3, 1));
    shortcut_ = register_module("shortcut", conv(in, out, 1, 2));
    n1_ = register_module("n1", torch::nn::GroupNorm(groups_for(out), out));
    n2_ = register_module("n2", torch::nn::GroupNorm(groups_for(out), out));
  }
  torch::Tensor forward(const torch::Tensor& x) {
    const torch::Tensor h = torch::relu(n1_(c1_(x)));
    return torch::relu(n2_(c2_(h)) + shortcut_(x));
  }

 private:
  torch::nn::Conv2d c1_{nullptr}, c2_{nullptr}, shortcut_{nullptr};
  torch::nn::GroupNorm n1_{nullptr}, n2_{nullptr};
};
TORCH_MODULE(ResidualStage);

}  // namespace

VisionEncoderImpl::VisionEncoderImpl(const ModelOptions& o) {
  const std::int64_t width = o.width;
  if (!o.vision_encoder.empty()) {
    try {
      scripted_ = std::make_shared<torch::jit::Module>(torch::jit::load(o.vision_encoder));
    } catch (const c10::Error& e) {
      const std::string what = e.what();
      throw CoreError("vision_encoder '" + o.vision_encoder +
                      "' is not a TorchScript file: " + what.substr(0, what.find('\n')));
    }
    for (const auto& p : scripted_->named_parameters(true)) {
      std::string name = "scripted_" + p.name;
      std::replace(name.begin(), name.end(), '.', '_');
      register_parameter(name, p.value);
    }
    torch::NoGradGuard no_grad;
    scripted_->eval();
    const torch::jit::IValue probe = scripted_->forward({torch::zeros({1, 3, o.image_size, o.image_size})});
    if (!probe.isTensor() || probe.toTensor().dim() != 4) {
      throw CoreError("vision_encoder '" + o.vision_encoder + "' must return one B x C x h x w tensor for " +
                      std::to_string(o.image_size) + "x" + std::to_string(o.image_size) + " images");
    }
    scripted_->train();
    projection_ =
        register_module("projection", torch::nn::Conv2d(torch::nn::Conv2dOptions(probe.toTensor().size(1), width, 1)));
    return;
  }
  const std::vector<int>& c = o.vision_channels;
  net_ = register_module(
      "net", torch::nn::Sequential(conv(3, c[0], 3, 2), torch::nn::GroupNorm(groups_for(c[0]), c[0]), torch::nn::ReLU(),
                                   ResidualStage(c[0], c[1]), ResidualStage(c[1], c[2]), ResidualStage(c[2], c[3]),
                                   torch::nn::Conv2d(torch::nn::Conv2dOptions(c[3], width, 1))));
}

torch::Tensor VisionEncoderImpl::forward(const torch::Tensor& images) {
  if (scripted_) return projection_(scripted_->forward({images}).toTensor());
  // ImageNet-like centring keeps the first layer's inputs near zero.
  return net_->forward((images - 0.5) * 4.0);
}

void VisionEncoderImpl::train(bool on) {
  torch::nn::Module::train(on);
  if (scripted_) scripted_->train(on);
}

// --- The network ----------------------------------------------------------------------------

namespace {
enum TokenType : std::int64_t { kStatic = 0, kRoi = 1, kText = 2, kProprio = 3, kQuery = 4, kCameras = 5 };
}  // namespace

CavlaNetImpl::CavlaNetImpl(const ModelOptions& o, std::int64_t vocabulary) : options_(o) {
  o.validate();
  const std::int64_t D = o.width, cams = static_cast<std::int64_t>(o.cameras.size());
  for (const std::string& cam : o.cameras) {
    vision_.emplace(cam, register_module("vision_" + cam, VisionEncoder(o)));
    if (o.use_depth) {
      PointNetOptions p;
      p.width = D;
      depth_.emplace(cam, register_module("depth_" + cam, PointNetEncoder(p)));
    }
  }
  word_ = register_module("word", torch::nn::Embedding(vocabulary, D));
  torch::nn::init::normal_(word_->weight, 0.0, 0.02);
  auto param = [&](const char* name, std::vector<std::int64_t> shape) {
    return register_parameter(name, torch::randn(shape) * 0.02);
  };
  text_position_ = param("text_position", {o.max_text_tokens, D});
  static_position_ = param("static_position", {o.static_grid * o.static_grid, D});
  wrist_position_ = param("wrist_position", {o.wrist_grid * o.wrist_grid, D});
  type_ = param("type", {kCameras + 2 * cams, D});
  queries_ = param("queries", {o.chunk, D});
  outside_roi_ = param("outside_roi", {D});
  for (int i = 0; i < o.text_layers; ++i) {
    text_blocks_.push_back(register_module("text_block" + std::to_string(i), TransformerBlock(D, o.heads, o.ffn)));
  }
  for (int i = 0; i < o.fusion_layers; ++i) {
    fusion_blocks_.push_back(register_module("fusion_block" + std::to_string(i), TransformerBlock(D, o.heads, o.ffn)));
  }
  text_norm_ = register_module("text_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({D})));
  final_norm_ = register_module("final_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({D})));
  proprio_ = register_module("proprio", torch::nn::Sequential(torch::nn::Linear(o.proprio_dims(), D), torch::nn::GELU(),
                                                              torch::nn::Linear(D, D)));
  if (o.reads_entities()) {
    entity_ = register_module(
        "entity", torch::nn::Sequential(torch::nn::Linear(kEntityDims, D), torch::nn::GELU(), torch::nn::Linear(D, D)));
    entity_slot_ = param("entity_slot", {o.roi_entities, D});
  }
  const std::int64_t H = o.action_hypotheses;
  head_ = register_module(
      "head", torch::nn::Sequential(torch::nn::Linear(D, D), torch::nn::GELU(), torch::nn::Linear(D, H * kActionDims)));
  if (H > 1) {
    head_score_ = register_module(
        "head_score", torch::nn::Sequential(torch::nn::Linear(D, D), torch::nn::GELU(), torch::nn::Linear(D, H)));
  }
}

torch::Tensor ActionHypotheses::chosen() const {
  if (chunks.size(1) == 1) return chunks.select(1, 0);
  const torch::Tensor best = scores.argmax(1).view({-1, 1, 1, 1}).expand({-1, 1, chunks.size(2), chunks.size(3)});
  return chunks.gather(1, best).squeeze(1);
}

torch::Tensor CavlaNetImpl::encode_text(const torch::Tensor& text) {
  const auto L = text.size(1);
  if (L > options_.max_text_tokens) {
    throw CoreError("text has " + std::to_string(L) + " tokens, the model reads at most " +
                    std::to_string(options_.max_text_tokens));
  }
  torch::Tensor x = word_(text) + text_position_.slice(0, 0, L) + type_[kText];
  const torch::Tensor pad = text.eq(Tokenizer::kPad);
  for (auto& b : text_blocks_) x = b->forward(x, pad);
  return text_norm_(x);
}

torch::Tensor CavlaNetImpl::forward(const PolicyBatch& batch, bool lean) {
  return forward_encoded(batch, encode_text(batch.text), lean);
}

torch::Tensor CavlaNetImpl::forward_encoded(const PolicyBatch& batch, const torch::Tensor& text_tokens, bool lean) {
  return decode(fused_queries(batch, text_tokens, lean)).chosen();
}

ActionHypotheses CavlaNetImpl::forward_hypotheses(const PolicyBatch& batch) {
  return decode(fused_queries(batch, encode_text(batch.text), false));
}

ActionHypotheses CavlaNetImpl::decode(const torch::Tensor& queries) {
  const auto B = queries.size(0), K = queries.size(1);
  const std::int64_t H = options_.action_hypotheses;
  ActionHypotheses out;
  // The head's outputs are H blocks of 10 per waypoint: proposal h is columns [10 h, 10 h + 10).
  out.chunks = head_->forward(queries).view({B, K, H, kActionDims}).permute({0, 2, 1, 3});
  if (H > 1) out.scores = head_score_->forward(queries.detach().mean(1));
  return out;
}

torch::Tensor CavlaNetImpl::fused_queries(const PolicyBatch& batch, const torch::Tensor& text_tokens, bool lean) {
  const ModelOptions& o = options_;
  const auto B = batch.proprio.size(0);
  std::vector<torch::Tensor> tokens;
  std::int64_t camera_index = 0;
  for (const std::string& cam : o.cameras) {
    const auto it = batch.images.find(cam);
    if (it == batch.images.end()) throw CoreError("the batch has no image of camera '" + cam + "'");
    torch::Tensor f = vision_.at(cam)->forward(it->second);  // B x D x g x g
    if (cam == o.static_camera) {
      if (f.size(2) != o.static_grid) f = torch::adaptive_avg_pool2d(f, {o.static_grid, o.static_grid});
      torch::Tensor v = f.flatten(2).transpose(1, 2) + static_position_ + type_[kStatic];  // B x G^2 x D
      // Pool(v, M): w = 1 where ROI is off for the sample or the mask is empty.
      torch::Tensor w = torch::ones({B, o.static_grid * o.static_grid, 1}, v.options());
      if (o.use_roi && batch.roi_weights.defined()) {
        const torch::Tensor m = batch.roi_weights.reshape({B, -1, 1}).to(v.dtype());
        torch::Tensor on = m.sum({1, 2}).gt(0);
        if (batch.roi_enabled.defined()) on = on.logical_and(batch.roi_enabled);
        w = torch::where(on.view({B, 1, 1}), m, w);
      }
      const torch::Tensor pooled = (w * v).sum(1, true) / w.sum(1, true).clamp_min(1e-6);
      tokens.push_back(w * v + (1.0 - w) * outside_roi_);
      tokens.push_back(pooled + type_[kRoi]);
    } else {
      f = torch::adaptive_avg_pool2d(f, {o.wrist_grid, o.wrist_grid});
      tokens.push_back(f.flatten(2).transpose(1, 2) + wrist_position_ + type_[kCameras + camera_index]);
    }
    ++camera_index;
  }
  const std::int64_t text_begin = std::accumulate(tokens.begin(), tokens.end(), std::int64_t{0},
                                                  [](std::int64_t n, const torch::Tensor& t) { return n + t.size(1); });
  tokens.push_back(text_tokens);
  torch::Tensor proprio = batch.proprio;
  if (proprio.dim() != 2 || proprio.size(1) != o.proprio_dims()) {
    throw CoreError("the batch's proprioception has " + std::to_string(proprio.dim() == 2 ? proprio.size(1) : -1) +
                    " numbers per sample, the model reads " + std::to_string(o.proprio_dims()));
  }
  if (!o.proprio_pose) {
    // Only the gripper width reaches the network (the index of encode_proprio's layout).
    torch::Tensor keep = torch::zeros({o.proprio_dims()}, proprio.options());
    keep[kProprioGripperIndex] = 1.0;
    proprio = proprio * keep;
  }
  tokens.push_back(proprio_->forward(proprio).unsqueeze(1) + type_[kProprio]);
  if (entity_) {
    const std::int64_t E = o.roi_entities;
    torch::Tensor e = batch.entities.defined() ? batch.entities : torch::zeros({B, E, kEntityDims}, proprio.options());
    if (e.size(1) != E || e.size(2) != kEntityDims) {
      throw CoreError("the batch's ROI entities are " + std::to_string(e.size(1)) + " x " + std::to_string(e.size(2)) +
                      ", the model reads " + std::to_string(E) + " x " + std::to_string(kEntityDims));
    }
    // A sample trained (or run) without ROI sees no entity either.
    if (batch.roi_enabled.defined()) e = e * batch.roi_enabled.view({B, 1, 1}).to(e.dtype());
    tokens.push_back(entity_->forward(e) + entity_slot_);
  }
  if (o.use_depth) {
    const auto cams = static_cast<std::int64_t>(o.cameras.size());
    for (std::int64_t i = 0; i < cams; ++i) {
      const std::string& cam = o.cameras[static_cast<std::size_t>(i)];
      const auto it = batch.points.find(cam);
      if (it == batch.points.end()) throw CoreError("the batch has no points of camera '" + cam + "'");
      tokens.push_back(depth_.at(cam)->encode(it->second, batch.has_depth.select(1, i)).unsqueeze(1) +
                       type_[kCameras + cams + i]);
    }
  }
  tokens.push_back(queries_.unsqueeze(0).expand({B, o.chunk, o.width}) + type_[kQuery]);
  torch::Tensor x = torch::cat(tokens, 1);
  // Only the text's padding is hidden from attention.
  torch::Tensor pad = torch::zeros({B, x.size(1)}, torch::TensorOptions().dtype(torch::kBool));
  pad.slice(1, text_begin, text_begin + batch.text.size(1)) = batch.text.eq(Tokenizer::kPad);
  for (std::size_t i = 0; i < fusion_blocks_.size(); ++i) {
    const bool last = i + 1 == fusion_blocks_.size();
    x = fusion_blocks_[i]->forward(x, pad, lean && last ? o.chunk : 0);
  }
  return final_norm_(x.slice(1, x.size(1) - o.chunk, x.size(1)));
}

void CavlaNetImpl::enable_lora(std::int64_t rank, double alpha) {
  for (auto* blocks : {&text_blocks_, &fusion_blocks_}) {
    for (auto& b : *blocks) {
      for (auto l : b->linears()) l->enable_lora(rank, alpha);
    }
  }
}

void CavlaNetImpl::freeze_for_lora() {
  for (auto& p : named_parameters(true)) {
    const std::string& n = p.key();
    const bool trains = n.find("lora_") != std::string::npos || n.rfind("depth_", 0) == 0 ||
                        n.rfind("entity", 0) == 0 || n.rfind("head", 0) == 0 || n == "queries";
    p.value().set_requires_grad(trains);
  }
}

void CavlaNetImpl::merge_lora() {
  for (auto* blocks : {&text_blocks_, &fusion_blocks_}) {
    for (auto& b : *blocks) {
      for (auto l : b->linears()) l->merge();
    }
  }
}

std::vector<std::pair<std::string, torch::Tensor>> CavlaNetImpl::adapter_parameters() const {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : named_parameters(true)) {
    if (p.key().find("lora_") != std::string::npos) out.emplace_back(p.key(), p.value());
  }
  return out;
}

std::int64_t CavlaNetImpl::parameter_count() const {
  std::int64_t n = 0;
  for (const auto& p : parameters(true)) n += p.numel();
  return n;
}

torch::Tensor action_l1(const torch::Tensor& predicted, const torch::Tensor& target) {
  return (predicted - target).abs().mean(-1);
}

torch::Tensor hypotheses_loss(const ActionHypotheses& h, const torch::Tensor& target) {
  if (h.chunks.size(1) == 1) return action_l1(h.chunks.select(1, 0), target).mean(-1);
  // A little of every proposal's error, so that one that starts far from every demo still moves
  // towards them rather than staying unused ("relaxed" winner takes all).
  constexpr double kOthers = 0.05;
  const torch::Tensor l1 = (h.chunks - target.unsqueeze(1)).abs().mean({2, 3});  // B x H
  const torch::Tensor winner = l1.detach().argmin(1);
  const torch::Tensor nearest = l1.gather(1, winner.unsqueeze(1)).squeeze(1);
  return (1.0 - kOthers) * nearest + kOthers * l1.mean(1) +
         torch::nn::functional::cross_entropy(h.scores, winner,
                                              torch::nn::functional::CrossEntropyFuncOptions().reduction(torch::kNone));
}

}  // namespace cavla
