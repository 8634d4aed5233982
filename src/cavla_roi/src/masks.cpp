#include "cavla_roi/masks.hpp"

#include <cavla_depth/point_cloud.hpp>
#include <opencv2/imgproc.hpp>

#include "cavla_roi/entities.hpp"

namespace cavla {
namespace {

std::string size_of(const Mask& m) { return std::to_string(m.width) + "x" + std::to_string(m.height); }

cv::Mat view(Mask& m) { return cv::Mat(m.height, m.width, CV_8UC1, m.data.data()); }

}  // namespace

const char* to_string(RoiCoverage c) {
  switch (c) {
    case RoiCoverage::kPartial:
      return "partial";
    case RoiCoverage::kEmpty:
      return "empty";
    case RoiCoverage::kFull:
      return "full";
  }
  return "?";
}

std::optional<Eigen::Vector3f> mask_centroid_B(const Image<float>& depth, const CameraModel& camera, const Mask& mask) {
  if (mask.width != depth.width || mask.height != depth.height || depth.width != camera.width ||
      depth.height != camera.height) {
    throw RoiError("mask_centroid_B: the mask is " + size_of(mask) + ", the depth image " +
                   std::to_string(depth.width) + "x" + std::to_string(depth.height) + ", camera '" + camera.name +
                   "' " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  // Depth outside the mask reads as "no return", so back-projection keeps the mask's points only.
  Image<float> masked = depth;
  for (std::size_t i = 0; i < masked.data.size(); ++i) {
    if (!mask.data[i]) masked.data[i] = 0.0f;
  }
  thread_local BackProjector projector;  // one ray table per camera
  const PointCloud cloud = projector.backproject(masked, camera, CloudFrame::kBase);
  if (cloud.empty()) return std::nullopt;
  return Eigen::Vector3f(cloud.xyz.rowwise().mean());
}

std::size_t count(const Mask& m) {
  std::size_t n = 0;
  for (std::uint8_t v : m.data) n += v ? 1 : 0;
  return n;
}

RoiMask make_roi_mask(int width, int height, const std::vector<const Mask*>& parts, const RoiOptions& o) {
  if (width < 1 || height < 1) {
    throw RoiError("ROI mask size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  }
  if (o.dilation_px < 0 || o.grid_rows < 1 || o.grid_cols < 1 || o.grid_rows > height || o.grid_cols > width) {
    throw RoiError("ROI options: dilation " + std::to_string(o.dilation_px) + " px and a " +
                   std::to_string(o.grid_rows) + "x" + std::to_string(o.grid_cols) + " grid do not fit a " +
                   std::to_string(width) + "x" + std::to_string(height) + " image");
  }
  RoiMask r;
  r.mask = Mask(width, height, 1, 0);
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const Mask* p = parts[k];
    if (!p) continue;
    if (p->width != width || p->height != height || p->channels != 1) {
      throw RoiError("ROI part " + std::to_string(k) + " is " + size_of(*p) + ", the image is " +
                     std::to_string(width) + "x" + std::to_string(height));
    }
    for (std::size_t i = 0; i < p->data.size(); ++i) r.mask.data[i] |= p->data[i] ? 1 : 0;
  }
  if (count(r.mask) == 0) {
    std::fill(r.mask.data.begin(), r.mask.data.end(), std::uint8_t{1});
    r.coverage = RoiCoverage::kEmpty;
    r.warnings.push_back("nothing was found: the ROI is the whole image");
  } else if (o.dilation_px > 0) {
    cv::Mat m = view(r.mask);
    const int k = 2 * o.dilation_px + 1;
    cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  }
  r.fraction = static_cast<double>(count(r.mask)) / static_cast<double>(r.mask.data.size());
  if (r.coverage != RoiCoverage::kEmpty && r.fraction >= 1.0) {
    r.coverage = RoiCoverage::kFull;
    r.warnings.push_back("the ROI covers the whole image");
  }
  r.patch_weights = patch_weights(r.mask, o.grid_rows, o.grid_cols);
  return r;
}

Eigen::MatrixXf patch_weights(const Mask& mask, int rows, int cols) {
  if (rows < 1 || cols < 1 || rows > mask.height || cols > mask.width) {
    throw RoiError("a " + std::to_string(rows) + "x" + std::to_string(cols) + " patch grid does not fit a " +
                   size_of(mask) + " mask");
  }
  Eigen::MatrixXf w = Eigen::MatrixXf::Zero(rows, cols);
  Eigen::MatrixXf n = Eigen::MatrixXf::Zero(rows, cols);
  for (int v = 0; v < mask.height; ++v) {
    const int r = v * rows / mask.height;
    for (int u = 0; u < mask.width; ++u) {
      const int c = u * cols / mask.width;
      n(r, c) += 1.0f;
      w(r, c) += mask.at(v, u) ? 1.0f : 0.0f;
    }
  }
  return w.cwiseQuotient(n);
}

double iou(const Mask& a, const Mask& b) {
  if (a.width != b.width || a.height != b.height) {
    throw RoiError("IoU of a " + size_of(a) + " and a " + size_of(b) + " mask");
  }
  std::size_t inter = 0, uni = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) {
    inter += (a.data[i] && b.data[i]) ? 1 : 0;
    uni += (a.data[i] || b.data[i]) ? 1 : 0;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

}  // namespace cavla
