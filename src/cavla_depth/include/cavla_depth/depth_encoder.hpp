#pragma once
/// @file depth_encoder.hpp
/// Depth tokens for callers that should not compile libtorch (the command line, the deployed
/// loop): one PointNet encoder per camera behind a pimpl, with Eigen in and out. Target
/// cavla_depth_encoder.
///
/// @code
///   cavla::DepthBranch branch(cavla::DepthConfig::load("configs/depth/default.yaml"));
///   cavla::DepthEncoder encoder({"agentview", "eye_in_hand"});
///   const Eigen::MatrixXf tokens = encoder.encode({branch.process(agent, agent_camera),
///                                                  branch.process(wrist, wrist_camera)});
///   // tokens: 256 x 2, one column per camera
/// @endcode

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cavla_depth/processing.hpp"

namespace cavla {

/// The encoder's shape (see PointNetEncoder in pointnet.hpp).
struct PointNetOptions {
  std::int64_t width = 256;        ///< output token size (the policy's model width)
  std::int64_t in_channels = 3;    ///< 3 (xyz) or 6 (xyz + rgb in [0, 1])
  bool feature_transform = false;  ///< the optional 64 x 64 transform after the first layer
  std::int64_t groups = 8;         ///< GroupNorm groups
};

/// One PointNet encoder per camera, in inference mode (no gradients).
class DepthEncoder {
 public:
  /// One encoder per name, initialized from `seed`. Throws DepthError on no cameras, a repeated
  /// name or bad options.
  explicit DepthEncoder(std::vector<std::string> cameras, const PointNetOptions& options = {}, std::uint64_t seed = 0);
  ~DepthEncoder();
  DepthEncoder(DepthEncoder&&) noexcept;
  DepthEncoder& operator=(DepthEncoder&&) noexcept;

  /// One token per camera (width x cameras): clouds[i] is camera i's sample. A cloud without
  /// depth (`has_depth` false) gets the learned "no depth" token. With 6 input channels the
  /// clouds must carry colour. Throws DepthError on a count or channel mismatch.
  Eigen::MatrixXf encode(const std::vector<SampledCloud>& clouds);
  /// Camera `camera`'s token from any number (>= 1) of points, 3 x M in metres: the
  /// all-pixels comparison of `cavla bench depth`. xyz only (in_channels must be 3).
  Eigen::VectorXf encode_points(std::size_t camera, const Eigen::Matrix3Xf& xyz);

  /// Writes / reads every camera's weights (torch's archive format). `load` throws DepthError
  /// when the file is missing or its cameras or shapes differ.
  void save(const std::string& path) const;
  void load(const std::string& path);

  const std::vector<std::string>& cameras() const;
  const PointNetOptions& options() const;
  /// Trainable parameters of one camera's encoder, without or with the final projection (and
  /// the no-depth token).
  std::int64_t parameter_count(bool with_projection) const;

  /// libtorch's intra-op threads for the whole process (libtorch may start with one).
  static void set_threads(int threads);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
