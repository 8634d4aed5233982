#include "cavla_depth/pointnet.hpp"

namespace cavla {
namespace {

torch::nn::GroupNorm norm(int64_t groups, int64_t channels) {
  return torch::nn::GroupNorm(torch::nn::GroupNormOptions(std::min(groups, channels), channels));
}

}  // namespace

SpatialTransformImpl::SpatialTransformImpl(int64_t k, int64_t groups) : k_(k) {
  conv1_ = register_module("conv1", torch::nn::Conv1d(torch::nn::Conv1dOptions(k, 64, 1)));
  conv2_ = register_module("conv2", torch::nn::Conv1d(torch::nn::Conv1dOptions(64, 128, 1)));
  conv3_ = register_module("conv3", torch::nn::Conv1d(torch::nn::Conv1dOptions(128, 1024, 1)));
  fc1_ = register_module("fc1", torch::nn::Linear(1024, 512));
  fc2_ = register_module("fc2", torch::nn::Linear(512, 256));
  fc3_ = register_module("fc3", torch::nn::Linear(256, k * k));
  n1_ = register_module("n1", norm(groups, 64));
  n2_ = register_module("n2", norm(groups, 128));
  n3_ = register_module("n3", norm(groups, 1024));
  n4_ = register_module("n4", norm(groups, 512));
  n5_ = register_module("n5", norm(groups, 256));
  // Start as the identity: the predicted residual is zero.
  torch::NoGradGuard no_grad;
  fc3_->weight.zero_();
  fc3_->bias.zero_();
}

torch::Tensor SpatialTransformImpl::forward(const torch::Tensor& x) {
  auto h = torch::relu(n1_(conv1_(x)));
  h = torch::relu(n2_(conv2_(h)));
  h = torch::relu(n3_(conv3_(h)));
  h = std::get<0>(h.max(2));
  h = torch::relu(n4_(fc1_(h)));
  h = torch::relu(n5_(fc2_(h)));
  h = fc3_(h).view({-1, k_, k_});
  return h + torch::eye(k_, x.options()).unsqueeze(0);
}

PointNetEncoderImpl::PointNetEncoderImpl(const PointNetOptions& o) : options_(o) {
  TORCH_CHECK(o.in_channels == 3 || o.in_channels == 6, "PointNetEncoder: in_channels must be 3 or 6, got ",
              o.in_channels);
  TORCH_CHECK(o.width >= 1, "PointNetEncoder: width must be >= 1, got ", o.width);
  input_stn_ = register_module("input_stn", SpatialTransform(3, o.groups));
  if (o.feature_transform) feature_stn_ = register_module("feature_stn", SpatialTransform(64, o.groups));
  conv1_ = register_module("conv1", torch::nn::Conv1d(torch::nn::Conv1dOptions(o.in_channels, 64, 1)));
  conv2_ = register_module("conv2", torch::nn::Conv1d(torch::nn::Conv1dOptions(64, 128, 1)));
  conv3_ = register_module("conv3", torch::nn::Conv1d(torch::nn::Conv1dOptions(128, 1024, 1)));
  n1_ = register_module("n1", norm(o.groups, 64));
  n2_ = register_module("n2", norm(o.groups, 128));
  n3_ = register_module("n3", norm(o.groups, 1024));
  projection_ = register_module("projection", torch::nn::Linear(1024, o.width));
  no_depth_ = register_parameter("no_depth", torch::zeros({o.width}));
}

PointNetOutput PointNetEncoderImpl::forward(const torch::Tensor& points) {
  TORCH_CHECK(points.dim() == 3 && points.size(2) == options_.in_channels, "PointNetEncoder: expected B x N x ",
              options_.in_channels, " points, got ", points.sizes());
  TORCH_CHECK(points.size(1) >= 1, "PointNetEncoder: no points");
  PointNetOutput out;
  auto x = points.transpose(1, 2);  // B x C x N
  out.input_transform = input_stn_(x.narrow(1, 0, 3));
  auto xyz = torch::bmm(out.input_transform.transpose(1, 2), x.narrow(1, 0, 3));  // rotate xyz only
  x = options_.in_channels == 3 ? xyz : torch::cat({xyz, x.narrow(1, 3, 3)}, 1);
  x = torch::relu(n1_(conv1_(x)));
  if (feature_stn_) {
    out.feature_matrix = feature_stn_(x);
    x = torch::bmm(out.feature_matrix->transpose(1, 2), x);
  }
  x = torch::relu(n2_(conv2_(x)));
  x = n3_(conv3_(x));
  out.embedding = projection_(std::get<0>(x.max(2)));
  return out;
}

torch::Tensor PointNetEncoderImpl::encode(const torch::Tensor& points, const torch::Tensor& has_depth) {
  const torch::Tensor e = forward(points).embedding;
  const torch::Tensor mask = has_depth.to(e.options().dtype(torch::kBool)).view({-1, 1});
  return torch::where(mask, e, no_depth_.unsqueeze(0).expand_as(e));
}

int64_t PointNetEncoderImpl::parameter_count(bool with_projection) const {
  int64_t n = 0;
  for (const auto& p : named_parameters()) {
    const bool projection = p.key().rfind("projection.", 0) == 0 || p.key() == "no_depth";
    if (with_projection || !projection) n += p.value().numel();
  }
  return n;
}

torch::Tensor orthogonality_loss(const torch::Tensor& A) {
  const auto I = torch::eye(A.size(1), A.options()).unsqueeze(0);
  return (I - torch::bmm(A, A.transpose(1, 2))).pow(2).sum({1, 2}).mean();
}

}  // namespace cavla
