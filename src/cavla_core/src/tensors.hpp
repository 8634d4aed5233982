#pragma once
// Workspace types to tensors (private to cavla_core; libtorch). One piece of code for training
// and inference, so that both feed the network the same way.

#include <torch/torch.h>

#include <cavla_common/types.hpp>
#include <cavla_depth/processing.hpp>
#include <cstring>
#include <string>
#include <vector>

#include "cavla_core/narrative.hpp"
#include "cavla_core/policy_config.hpp"

namespace cavla::core_detail {

/// What the text encoder reads: the narrative's steps with CoT (the instruction when it has
/// none), else the plain instruction.
inline std::string policy_text(const std::string& instruction, const Narrative& narrative, bool use_cot) {
  return use_cot && !narrative.steps.empty() ? narrative.text() : instruction;
}

/// 1 x L int64.
inline torch::Tensor ids_tensor(const std::vector<std::int64_t>& ids) {
  return torch::tensor(ids, torch::kInt64).unsqueeze(0);
}

/// 3 x S x S float in [0, 1] from H x W x 3 uint8 (bilinear resize when H or W differ from S).
inline torch::Tensor image_tensor(const Image<std::uint8_t>& rgb, int size) {
  if (rgb.empty() || rgb.channels != 3)
    throw CoreError("an image must have 3 channels, got " + std::to_string(rgb.channels));
  torch::Tensor t =
      torch::from_blob(const_cast<std::uint8_t*>(rgb.data.data()), {rgb.height, rgb.width, 3}, torch::kUInt8)
          .permute({2, 0, 1})
          .to(torch::kFloat32)
          .div(255.0);
  if (rgb.height != size || rgb.width != size) {
    t = torch::nn::functional::interpolate(t.unsqueeze(0), torch::nn::functional::InterpolateFuncOptions()
                                                               .size(std::vector<std::int64_t>{size, size})
                                                               .mode(torch::kBilinear)
                                                               .align_corners(false))
            .squeeze(0);
  }
  return t.contiguous();
}

/// N x 3 float.
inline torch::Tensor points_tensor(const SampledCloud& s) {
  const Eigen::Matrix3Xf& xyz = s.xyz;
  return torch::from_blob(const_cast<float*>(xyz.data()), {xyz.cols(), 3}, torch::kFloat32).clone();
}

inline torch::Tensor bools_tensor(const std::vector<bool>& b) {
  std::vector<std::uint8_t> v(b.begin(), b.end());
  return torch::tensor(v, torch::kUInt8).to(torch::kBool);
}

inline torch::Tensor vector_tensor(const Eigen::VectorXf& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {v.size()}, torch::kFloat32).clone();
}

/// G x G float from a (column-major) Eigen matrix, row-major as the patch grid is.
inline torch::Tensor grid_tensor(const Eigen::MatrixXf& m) {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  return torch::from_blob(const_cast<float*>(r.data()), {r.rows(), r.cols()}, torch::kFloat32).clone();
}

/// E x kEntityDims: encode_entity of the first E positions (zeros past the end) at TCP p_BE.
inline torch::Tensor entities_tensor(const std::vector<std::optional<Eigen::Vector3f>>& p_B,
                                     const Eigen::Vector3f& p_BE, std::int64_t E) {
  torch::Tensor t = torch::zeros({E, kEntityDims});
  for (std::int64_t i = 0; i < E && i < static_cast<std::int64_t>(p_B.size()); ++i) {
    const Eigen::Matrix<float, kEntityDims, 1> f = encode_entity(p_B[static_cast<std::size_t>(i)], p_BE);
    std::memcpy(t[i].data_ptr<float>(), f.data(), sizeof(float) * kEntityDims);
  }
  return t;
}

}  // namespace cavla::core_detail
