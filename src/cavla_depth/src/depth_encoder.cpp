#include "cavla_depth/depth_encoder.hpp"

#include <filesystem>
#include <set>

#include "cavla_depth/pointnet.hpp"

namespace cavla {

struct DepthEncoder::Impl {
  std::vector<std::string> cameras;
  PointNetOptions options;
  std::vector<PointNetEncoder> encoders;

  Eigen::VectorXf token(std::size_t camera, const torch::Tensor& points, bool has_depth) {
    const torch::InferenceMode inference;
    const torch::Tensor e = encoders[camera]->encode(points, torch::tensor({has_depth})).to(torch::kFloat).contiguous();
    return Eigen::Map<const Eigen::VectorXf>(e.data_ptr<float>(), e.size(1));
  }
};

DepthEncoder::DepthEncoder(std::vector<std::string> cameras, const PointNetOptions& options, std::uint64_t seed)
    : impl_(std::make_unique<Impl>()) {
  if (cameras.empty()) throw DepthError("DepthEncoder: no cameras");
  if (std::set<std::string>(cameras.begin(), cameras.end()).size() != cameras.size()) {
    throw DepthError("DepthEncoder: camera names repeat");
  }
  if (options.in_channels != 3 && options.in_channels != 6) {
    throw DepthError("DepthEncoder: in_channels must be 3 or 6, got " + std::to_string(options.in_channels));
  }
  if (options.width < 1 || options.groups < 1) {
    throw DepthError("DepthEncoder: width and groups must be >= 1, got width " + std::to_string(options.width) +
                     ", groups " + std::to_string(options.groups));
  }
  impl_->cameras = std::move(cameras);
  impl_->options = options;
  torch::manual_seed(seed);
  for (std::size_t i = 0; i < impl_->cameras.size(); ++i) {
    impl_->encoders.emplace_back(options);
    impl_->encoders.back()->eval();
  }
}

DepthEncoder::~DepthEncoder() = default;
DepthEncoder::DepthEncoder(DepthEncoder&&) noexcept = default;
DepthEncoder& DepthEncoder::operator=(DepthEncoder&&) noexcept = default;

Eigen::MatrixXf DepthEncoder::encode(const std::vector<SampledCloud>& clouds) {
  if (clouds.size() != impl_->cameras.size()) {
    throw DepthError("DepthEncoder::encode: " + std::to_string(clouds.size()) + " clouds for " +
                     std::to_string(impl_->cameras.size()) + " cameras");
  }
  Eigen::MatrixXf tokens(impl_->options.width, static_cast<Eigen::Index>(clouds.size()));
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    const SampledCloud& c = clouds[i];
    const int64_t n = c.xyz.cols();
    if (n < 1) throw DepthError("DepthEncoder::encode: cloud " + std::to_string(i) + " has no columns");
    // A 3 x N column-major matrix is N x 3 row-major in memory: the encoder's B x N x 3.
    torch::Tensor points = torch::from_blob(const_cast<float*>(c.xyz.data()), {1, n, 3}, torch::kFloat);  // read only
    if (impl_->options.in_channels == 6) {
      if (c.rgb.cols() != n) {
        throw DepthError("DepthEncoder::encode: camera '" + impl_->cameras[i] +
                         "' needs colour (6 input channels) but cloud " + std::to_string(i) + " has " +
                         std::to_string(c.rgb.cols()) + " colour columns for " + std::to_string(n) + " points");
      }
      const torch::Tensor rgb =
          torch::from_blob(const_cast<std::uint8_t*>(c.rgb.data()), {1, n, 3}, torch::kUInt8).to(torch::kFloat) / 255.0;
      points = torch::cat({points, rgb}, 2);
    }
    tokens.col(static_cast<Eigen::Index>(i)) = impl_->token(i, points, c.has_depth);
  }
  return tokens;
}

Eigen::VectorXf DepthEncoder::encode_points(std::size_t camera, const Eigen::Matrix3Xf& xyz) {
  if (camera >= impl_->cameras.size()) {
    throw DepthError("DepthEncoder::encode_points: camera index " + std::to_string(camera) + " of " +
                     std::to_string(impl_->cameras.size()));
  }
  if (impl_->options.in_channels != 3) throw DepthError("DepthEncoder::encode_points: needs 3 input channels");
  if (xyz.cols() < 1) throw DepthError("DepthEncoder::encode_points: no points");
  const torch::Tensor points = torch::from_blob(const_cast<float*>(xyz.data()), {1, xyz.cols(), 3}, torch::kFloat);
  return impl_->token(camera, points, true);
}

void DepthEncoder::save(const std::string& path) const {
  torch::serialize::OutputArchive archive;
  const PointNetOptions& o = impl_->options;
  archive.write("options",
                torch::tensor({o.width, o.in_channels, static_cast<int64_t>(o.feature_transform), o.groups}));
  for (std::size_t i = 0; i < impl_->cameras.size(); ++i) {
    torch::serialize::OutputArchive sub;
    impl_->encoders[i]->save(sub);
    archive.write("camera/" + impl_->cameras[i], sub);
  }
  archive.save_to(path);
}

void DepthEncoder::load(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw DepthError("DepthEncoder::load: no file '" + path + "'");
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(path);
    torch::Tensor options;
    archive.read("options", options);
    const PointNetOptions& o = impl_->options;
    const torch::Tensor expected =
        torch::tensor({o.width, o.in_channels, static_cast<int64_t>(o.feature_transform), o.groups});
    if (!torch::equal(options.to(torch::kLong), expected)) {
      throw DepthError("DepthEncoder::load: '" + path + "' holds encoders of another shape");
    }
    for (std::size_t i = 0; i < impl_->cameras.size(); ++i) {
      torch::serialize::InputArchive sub;
      if (!archive.try_read("camera/" + impl_->cameras[i], sub)) {
        throw DepthError("DepthEncoder::load: '" + path + "' has no encoder for camera '" + impl_->cameras[i] + "'");
      }
      impl_->encoders[i]->load(sub);
      impl_->encoders[i]->eval();
    }
  } catch (const c10::Error& e) {
    throw DepthError("DepthEncoder::load: '" + path + "': " + e.what_without_backtrace());
  }
}

const std::vector<std::string>& DepthEncoder::cameras() const { return impl_->cameras; }
const PointNetOptions& DepthEncoder::options() const { return impl_->options; }
std::int64_t DepthEncoder::parameter_count(bool with_projection) const {
  return impl_->encoders.front()->parameter_count(with_projection);
}

void DepthEncoder::set_threads(int threads) {
  if (threads < 1) throw DepthError("DepthEncoder::set_threads: threads must be >= 1, got " + std::to_string(threads));
  torch::set_num_threads(threads);
}

}  // namespace cavla
