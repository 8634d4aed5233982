#pragma once
/// @file model.hpp
/// The 3D-CAVLA network in libtorch (include only where libtorch is compiled; the deployed
/// loop uses policy.hpp). Tokens, all of width D:
///   - vision: a ResNet-style CNN per camera; the static camera gives a static_grid^2 patch grid,
///     the others are pooled to wrist_grid^2;
///   - TA-ROI, Pool(v, M) on the static camera's tokens with the patch weights w in [0, 1]:
///         v_i' = w_i v_i + (1 - w_i) e_out,    r = sum_i w_i v_i / sum_i w_i,
///     where e_out is a learned "outside the ROI" embedding and r an extra pooled token. With ROI
///     off (the ablation, the 30% of training samples, or an empty or full mask) w = 1: v' = v
///     and r is the plain mean, so a full mask and no ROI give the same output;
///   - text: word embeddings and a small transformer over the narrative (or the instruction);
///   - proprioception: an MLP of the 17 numbers; depth: one PointNet token per camera
///     (cavla_depth), the learned no-depth token where a camera had none;
///   - K action queries.
/// A bidirectional transformer over all of them decodes the whole chunk in one pass; an MLP
/// head maps each query to (xyz, 6-D rotation, gripper) in normalized units.

#include <torch/script.h>
#include <torch/torch.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cavla_core/policy_config.hpp"
#include "cavla_depth/pointnet.hpp"

namespace cavla {

/// A linear layer with an optional rank-r adapter: y = W x + b + (alpha / r) B A x. B starts at
/// zero, so an adapter changes nothing until trained; merge() folds it into W.
class LoraLinearImpl : public torch::nn::Module {
 public:
  LoraLinearImpl(std::int64_t in, std::int64_t out);
  torch::Tensor forward(const torch::Tensor& x);
  void enable_lora(std::int64_t rank, double alpha);
  /// W += (alpha / r) B A; the adapter is then removed.
  void merge();
  bool has_lora() const { return rank_ > 0; }
  torch::nn::Linear base{nullptr};
  torch::Tensor lora_a, lora_b;

 private:
  std::int64_t in_, out_, rank_ = 0;
  double scale_ = 0.0;
};
TORCH_MODULE(LoraLinear);

/// Pre-norm transformer block (self-attention and MLP), every linear layer a LoraLinear.
class TransformerBlockImpl : public torch::nn::Module {
 public:
  TransformerBlockImpl(std::int64_t width, std::int64_t heads, std::int64_t ffn);
  /// x: B x T x D; pad: B x T bool, true where a token must not be attended to (or undefined).
  /// Returns B x T x D, or with `query_rows` > 0 only the last `query_rows` tokens' outputs,
  /// B x query_rows x D: they attend to every token as before, and the other rows' attention
  /// and MLP are not computed.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& pad, std::int64_t query_rows = 0);
  std::vector<LoraLinear> linears() const { return {qkv_, out_, ff1_, ff2_}; }

 private:
  std::int64_t heads_;
  torch::nn::LayerNorm ln1_{nullptr}, ln2_{nullptr};
  LoraLinear qkv_{nullptr}, out_{nullptr}, ff1_{nullptr}, ff2_{nullptr};
};
TORCH_MODULE(TransformerBlock);

/// The image encoder. Built in: a ResNet-style CNN, a stride-2 stem and three stride-2
/// residual stages (GroupNorm), then a 1x1 projection to D: an (S/16) x (S/16) feature grid.
/// Or a TorchScript module (ModelOptions::vision_encoder) and a learned 1x1 projection of its
/// C feature channels to D; the module's parameters are registered here, so that they train,
/// save and load as the built-in ones do.
class VisionEncoderImpl : public torch::nn::Module {
 public:
  VisionEncoderImpl(const ModelOptions& options);
  /// images: B x 3 x S x S in [0, 1] -> B x D x h x w.
  torch::Tensor forward(const torch::Tensor& images);
  /// Also switches the TorchScript module's mode (its batch norms, dropout).
  void train(bool on = true) override;

 private:
  torch::nn::Sequential net_{nullptr};
  std::shared_ptr<torch::jit::Module> scripted_;
  torch::nn::Conv2d projection_{nullptr};
};
TORCH_MODULE(VisionEncoder);

/// One batch of inputs (B samples).
struct PolicyBatch {
  std::map<std::string, torch::Tensor> images;  ///< per camera: B x 3 x S x S, float in [0, 1]
  std::map<std::string, torch::Tensor> points;  ///< per camera: B x N x 3, metres (with use_depth)
  torch::Tensor has_depth;                      ///< B x cameras, bool (with use_depth)
  torch::Tensor proprio;                        ///< B x 17, normalized
  torch::Tensor text;                           ///< B x L, int64 token ids
  torch::Tensor roi_weights;                    ///< B x G x G in [0, 1] (G = static_grid), or undefined
  torch::Tensor roi_enabled;                    ///< B, bool: false = no pooling for that sample
  /// B x E x kEntityDims (E = ModelOptions::roi_entities; encode_entity), or undefined (none
  /// seen). Read only with TA-ROI, and zeroed where roi_enabled is false.
  torch::Tensor entities;
};

/// Every chunk the head proposes (ModelOptions::action_hypotheses = H), normalized actions.
struct ActionHypotheses {
  torch::Tensor chunks;  ///< B x H x K x 10
  torch::Tensor scores;  ///< B x H logits: which proposal the network takes (undefined with H = 1)
  /// B x K x 10: each sample's best-scored proposal, what forward() returns.
  torch::Tensor chosen() const;
};

class CavlaNetImpl : public torch::nn::Module {
 public:
  CavlaNetImpl(const ModelOptions& options, std::int64_t vocabulary);
  /// B x K x 10, normalized actions (`lean`: as forward_encoded's).
  torch::Tensor forward(const PolicyBatch& batch, bool lean = false);
  /// The text encoder alone (B x L x D): a task's narrative is encoded once, not per step.
  torch::Tensor encode_text(const torch::Tensor& text);
  /// forward() with the text already encoded. With `lean`, the same actions for less work:
  /// the last fusion block computes only the chunk's query rows, the only ones the head reads.
  /// Inference (CavlaPolicy::act, the export) is lean; training keeps every row, so that a
  /// training run's arithmetic, and the checkpoint train_default.sh reproduces, do not change.
  torch::Tensor forward_encoded(const PolicyBatch& batch, const torch::Tensor& text_tokens, bool lean = false);
  /// Every proposal and its score, for training (forward() is their chosen()). The scores are
  /// read from the fused tokens without passing gradients back into them: learning which
  /// proposal fits never pulls on what the proposals are made from.
  ActionHypotheses forward_hypotheses(const PolicyBatch& batch);

  /// Adds rank-r adapters to every transformer linear layer (text and fusion).
  void enable_lora(std::int64_t rank, double alpha);
  /// Freezes everything but the adapters, the depth encoders and the heads (the LoRA recipe).
  void freeze_for_lora();
  void merge_lora();
  /// Parameters whose name marks them as adapters ("lora_a", "lora_b").
  std::vector<std::pair<std::string, torch::Tensor>> adapter_parameters() const;
  const ModelOptions& options() const { return options_; }
  std::int64_t parameter_count() const;

 private:
  ModelOptions options_;
  std::map<std::string, VisionEncoder> vision_;
  std::map<std::string, PointNetEncoder> depth_;
  torch::nn::Embedding word_{nullptr};
  torch::Tensor text_position_, static_position_, wrist_position_, type_, queries_, outside_roi_;
  std::vector<TransformerBlock> text_blocks_, fusion_blocks_;
  torch::nn::LayerNorm text_norm_{nullptr}, final_norm_{nullptr};
  /// The chunk's query rows after the last fusion block (B x K x D), normalized.
  torch::Tensor fused_queries(const PolicyBatch& batch, const torch::Tensor& text_tokens, bool lean);
  ActionHypotheses decode(const torch::Tensor& queries);

  torch::nn::Sequential proprio_{nullptr}, head_{nullptr};
  torch::nn::Sequential head_score_{nullptr};  // with action_hypotheses > 1: pooled queries -> H
  torch::nn::Sequential entity_{nullptr};      // with roi_entities: features -> D
  torch::Tensor entity_slot_;                  // E x D: which entity (and the token's type)
};
TORCH_MODULE(CavlaNet);

/// Rows (B x K) of a chunk's L1 loss on normalized actions: the training objective.
torch::Tensor action_l1(const torch::Tensor& predicted, const torch::Tensor& target);
/// Rows (B) of the training objective for `h` against `target` (B x K x 10). With one proposal,
/// the chunk's mean L1. With several: the L1 of the proposal nearest the target (plus 5% of
/// every proposal's, so that none is left behind), and the scores' cross-entropy against which
/// one that was.
torch::Tensor hypotheses_loss(const ActionHypotheses& h, const torch::Tensor& target);

}  // namespace cavla
