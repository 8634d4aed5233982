#include "cavla_roi/masks.hpp"

#include <algorithm>
#include <cavla_depth/point_cloud.hpp>
#include <limits>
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

namespace {

/// The mask's points with depth, base frame. Throws RoiError, naming `who`, on a size mismatch.
PointCloud masked_cloud_B(const char* who, const Image<float>& depth, const CameraModel& camera, const Mask& mask) {
  if (mask.width != depth.width || mask.height != depth.height || depth.width != camera.width ||
      depth.height != camera.height) {
    throw RoiError(std::string(who) + ": the mask is " + size_of(mask) + ", the depth image " +
                   std::to_string(depth.width) + "x" + std::to_string(depth.height) + ", camera '" + camera.name +
                   "' " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  // Depth outside the mask reads as "no return", so back-projection keeps the mask's points only.
  Image<float> masked = depth;
  for (std::size_t i = 0; i < masked.data.size(); ++i) {
    if (!mask.data[i]) masked.data[i] = 0.0f;
  }
  thread_local BackProjector projector;  // one ray table per camera
  return projector.backproject(masked, camera, CloudFrame::kBase);
}

/// The `q` quantile of a non-empty cloud's heights, m.
float height_quantile(const PointCloud& cloud, double q) {
  std::vector<float> z(static_cast<std::size_t>(cloud.size()));
  for (Eigen::Index i = 0; i < cloud.size(); ++i) z[static_cast<std::size_t>(i)] = cloud.xyz(2, i);
  const auto at = z.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(z.size() - 1));
  std::nth_element(z.begin(), at, z.end());
  return *at;
}

/// The x-y extent of the cloud's points at or above `z_min`, m.
void extent_above(const PointCloud& cloud, float z_min, Eigen::Vector2f& lo, Eigen::Vector2f& hi) {
  lo = Eigen::Vector2f::Constant(std::numeric_limits<float>::max());
  hi = -lo;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    if (cloud.xyz(2, i) < z_min) continue;
    lo = lo.cwiseMin(cloud.xyz.col(i).head<2>());
    hi = hi.cwiseMax(cloud.xyz.col(i).head<2>());
  }
}

}  // namespace

std::optional<Eigen::Vector3f> mask_centroid_B(const Image<float>& depth, const CameraModel& camera, const Mask& mask) {
  const PointCloud cloud = masked_cloud_B("mask_centroid_B", depth, camera, mask);
  if (cloud.empty()) return std::nullopt;
  return Eigen::Vector3f(cloud.xyz.rowwise().mean());
}

namespace {

/// mask_top_centre_B of the mask's cloud, non-empty.
Eigen::Vector3f top_centre(const PointCloud& cloud, float top_band_m) {
  // The 90th percentile, not the highest point: a mask's edge may catch a pixel of something taller.
  const float top = height_quantile(cloud, 0.9);
  // The middle of the top band's extent, not its mean: the band also takes in the side's upper
  // rim where the camera sees it, which stands at the top face's edge, not inside it.
  Eigen::Vector2f lo, hi;
  extent_above(cloud, top - top_band_m, lo, hi);
  const Eigen::Vector2f xy = 0.5f * (lo + hi);  // the percentile's own point is in the band
  return Eigen::Vector3f(xy.x(), xy.y(), top);
}

}  // namespace

std::optional<Eigen::Vector3f> mask_top_centre_B(const Image<float>& depth, const CameraModel& camera, const Mask& mask,
                                                 float top_band_m) {
  if (!(top_band_m >= 0.0f))
    throw RoiError("mask_top_centre_B: top_band_m must be >= 0, got " + std::to_string(top_band_m));
  const PointCloud cloud = masked_cloud_B("mask_top_centre_B", depth, camera, mask);
  if (cloud.empty()) return std::nullopt;
  return top_centre(cloud, top_band_m);
}

std::optional<Eigen::Vector3f> free_place_B(const Image<float>& depth, const CameraModel& camera, const Mask& place,
                                            const std::vector<const Mask*>& occupants, const FreePlaceOptions& o) {
  if (!(o.cell_m > 0.0) || !(o.margin_m >= 0.0) || !(o.flat_m >= 0.0)) {
    throw RoiError("free_place_B: cell_m must be > 0, margin_m and flat_m >= 0; got " + std::to_string(o.cell_m) +
                   ", " + std::to_string(o.margin_m) + ", " + std::to_string(o.flat_m));
  }
  const PointCloud cloud = masked_cloud_B("free_place_B", depth, camera, place);
  if (cloud.empty()) return std::nullopt;
  const std::optional<Eigen::Vector3f> centre = top_centre(cloud, kTopBandM);
  // Only a flat place (an area on the table) has room to measure; a basket is its top's centre.
  if (height_quantile(cloud, 0.9) - height_quantile(cloud, 0.1) > o.flat_m) return centre;
  Eigen::Vector2f lo, hi;
  extent_above(cloud, -std::numeric_limits<float>::max(), lo, hi);
  // Where the occupants stand on the place: within a centimetre of its extent. One beside it
  // (a compound's other object waiting at its start) leaves the empty place its centre.
  constexpr auto kOnItM = static_cast<float>(kOnPlaceM);
  std::vector<Eigen::Vector2f> taken;
  for (std::size_t k = 0; k < occupants.size(); ++k) {
    if (!occupants[k]) continue;
    const PointCloud c = masked_cloud_B("free_place_B (occupant)", depth, camera, *occupants[k]);
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      const Eigen::Vector2f xy = c.xyz.col(i).head<2>();
      if ((xy.array() >= lo.array() - kOnItM).all() && (xy.array() <= hi.array() + kOnItM).all()) taken.push_back(xy);
    }
  }
  if (taken.empty()) return centre;  // the empty place: its centre, as in every single motion
  // Out to margin_m inside its edge (cavla_common's rule, which the bench's expert places by too).
  const Eigen::Vector2f half = ((0.5f * (hi - lo)).array() - static_cast<float>(o.margin_m)).cwiseMax(0.0f);
  const Eigen::Vector2f best = free_spot_xy(centre->head<2>(), half, taken, o.cell_m);
  return Eigen::Vector3f(best.x(), best.y(), centre->z());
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
