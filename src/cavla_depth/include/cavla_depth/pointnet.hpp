#pragma once
/// @file pointnet.hpp
/// The PointNet-style depth encoder of 3D-CAVLA (libtorch; target cavla_depth_encoder): one
/// token per camera from its N sampled points.
///
/// Layers, after PointNet: an input spatial transform net (Conv1d 3-64-128-1024, max-pool,
/// FC 1024-512-256-9, starting as the identity), shared Conv1d 3-64-128-1024, an optional 64x64
/// feature transform, a max-pool over points, and a linear projection to the model width.
/// Normalization is GroupNorm (8 groups) after every hidden layer: it behaves the same at batch
/// size 1 in inference as in training, unlike BatchNorm.
///
/// @code
///   cavla::PointNetEncoder encoder(cavla::PointNetOptions{});   // width 256
///   const cavla::PointNetOutput out = encoder->forward(points);   // points: B x N x 3, metres
///   // out.embedding: B x 256; out.input_transform: B x 3 x 3
/// @endcode

#include <torch/torch.h>

#include <optional>

#include "cavla_depth/depth_encoder.hpp"  // PointNetOptions

namespace cavla {

struct PointNetOutput {
  torch::Tensor embedding;                      ///< B x width
  torch::Tensor input_transform;                ///< B x 3 x 3
  std::optional<torch::Tensor> feature_matrix;  ///< B x 64 x 64 with feature_transform
};

/// A k x k transform predicted from the points, initialized to the identity (the last layer's
/// weights and bias start at zero; the identity is added).
class SpatialTransformImpl : public torch::nn::Module {
 public:
  SpatialTransformImpl(int64_t k, int64_t groups);
  /// x: B x k x N -> B x k x k.
  torch::Tensor forward(const torch::Tensor& x);

 private:
  int64_t k_;
  torch::nn::Conv1d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr};
  torch::nn::Linear fc1_{nullptr}, fc2_{nullptr}, fc3_{nullptr};
  torch::nn::GroupNorm n1_{nullptr}, n2_{nullptr}, n3_{nullptr}, n4_{nullptr}, n5_{nullptr};
};
TORCH_MODULE(SpatialTransform);

class PointNetEncoderImpl : public torch::nn::Module {
 public:
  explicit PointNetEncoderImpl(const PointNetOptions& options = {});
  /// points: B x N x C (C = in_channels), metres. Max-pooling makes the output independent of
  /// the order of the points.
  PointNetOutput forward(const torch::Tensor& points);
  /// The embedding, with a learned "no depth" token in the rows where has_depth (B, bool) is
  /// false: a camera whose depth had no valid pixel (SampledCloud::has_depth).
  torch::Tensor encode(const torch::Tensor& points, const torch::Tensor& has_depth);
  /// Trainable parameters, without or with the final projection.
  int64_t parameter_count(bool with_projection) const;
  const PointNetOptions& options() const { return options_; }

 private:
  PointNetOptions options_;
  SpatialTransform input_stn_{nullptr}, feature_stn_{nullptr};
  torch::nn::Conv1d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr};
  torch::nn::GroupNorm n1_{nullptr}, n2_{nullptr}, n3_{nullptr};
  torch::nn::Linear projection_{nullptr};
  torch::Tensor no_depth_;
};
TORCH_MODULE(PointNetEncoder);

/// PointNet's regularizer on a feature transform A: mean over the batch of ||I - A A^T||_F^2.
/// The paper's weight is 0.001.
torch::Tensor orthogonality_loss(const torch::Tensor& A);

}  // namespace cavla
