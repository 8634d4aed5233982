#include <cmath>
#include <sstream>

#include "cavla_depth/point_cloud.hpp"

namespace cavla {

BackprojectStats& BackprojectStats::operator+=(const BackprojectStats& o) {
  pixels += o.pixels;
  valid += o.valid;
  zero += o.zero;
  not_finite += o.not_finite;
  negative += o.negative;
  out_of_range += o.out_of_range;
  return *this;
}

const BackProjector::Rays& BackProjector::rays(const CameraModel& c) {
  std::ostringstream key;
  key.precision(17);
  key << c.name << '/' << c.width << 'x' << c.height << '/' << c.fx << '/' << c.fy << '/' << c.cx << '/' << c.cy;
  auto it = rays_.find(key.str());
  if (it != rays_.end()) return it->second;
  try {
    c.validate();
  } catch (const InvalidArgument& e) {
    throw DepthError(std::string("back-projection: ") + e.what());
  }
  Rays r;
  const Eigen::Index n = static_cast<Eigen::Index>(c.width) * c.height;
  r.x.resize(n);
  r.y.resize(n);
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const Eigen::Index i = static_cast<Eigen::Index>(v) * c.width + u;
      r.x(i) = static_cast<float>((u - c.cx) / c.fx);
      r.y(i) = static_cast<float>((v - c.cy) / c.fy);
    }
  }
  return rays_.emplace(key.str(), std::move(r)).first->second;
}

PointCloud BackProjector::project(const float* depth, const std::uint8_t* rgb, const CameraModel& c, CloudFrame frame,
                                  BackprojectStats* stats) {
  const Rays& r = rays(c);
  const Eigen::Index n = r.x.size();
  const Eigen::Map<const Eigen::ArrayXf> z(depth, n);
  // Classify every pixel, then gather the valid ones.
  const float lo = static_cast<float>(c.depth_min_m), hi = static_cast<float>(c.depth_max_m);
  BackprojectStats s;
  s.pixels = static_cast<std::size_t>(n);
  std::vector<Eigen::Index> keep;
  keep.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    const float d = z(i);
    if (!std::isfinite(d)) {
      ++s.not_finite;
    } else if (d == 0.0f) {
      ++s.zero;
    } else if (d < 0.0f) {
      ++s.negative;
    } else if (d < lo || d > hi) {
      ++s.out_of_range;
    } else {
      keep.push_back(i);
    }
  }
  s.valid = keep.size();
  PointCloud cloud;
  cloud.frame = frame;
  const Eigen::Index m = static_cast<Eigen::Index>(keep.size());
  cloud.xyz.resize(3, m);
  if (rgb) cloud.rgb.resize(3, m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Eigen::Index i = keep[static_cast<std::size_t>(k)];
    const float d = z(i);
    cloud.xyz.col(k) << r.x(i) * d, r.y(i) * d, d;
    if (rgb) cloud.rgb.col(k) << rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2];
  }
  if (frame == CloudFrame::kBase && m > 0) {
    const Eigen::Matrix3f R = c.X_BC.linear().cast<float>();
    const Eigen::Vector3f t = c.X_BC.translation().cast<float>();
    cloud.xyz = (R * cloud.xyz).colwise() + t;
  }
  if (stats) *stats += s;
  return cloud;
}

PointCloud BackProjector::backproject(const Image<float>& depth, const CameraModel& camera, CloudFrame frame,
                                      BackprojectStats* stats, const Image<std::uint8_t>* rgb) {
  if (depth.width != camera.width || depth.height != camera.height || depth.channels != 1) {
    std::ostringstream m;
    m << "back-projection: depth image is " << depth.width << "x" << depth.height << "x" << depth.channels
      << " but camera '" << camera.name << "' is " << camera.width << "x" << camera.height
      << " (resize or crop the CameraModel with the image)";
    throw DepthError(m.str());
  }
  if (rgb && (rgb->width != depth.width || rgb->height != depth.height || rgb->channels != 3)) {
    std::ostringstream m;
    m << "back-projection: colour image is " << rgb->width << "x" << rgb->height << "x" << rgb->channels
      << " but the depth image is " << depth.width << "x" << depth.height;
    throw DepthError(m.str());
  }
  return project(depth.data.data(), rgb ? rgb->data.data() : nullptr, camera, frame, stats);
}

PointCloud BackProjector::backproject(const RgbdFrame& f, const CameraModel& camera, CloudFrame out_frame,
                                      BackprojectStats* stats, bool with_colour) {
  return backproject(f.depth, camera, out_frame, stats, with_colour && !f.rgb.empty() ? &f.rgb : nullptr);
}

std::vector<PointCloud> BackProjector::backproject_batch(const std::vector<float>& depth_bhw, std::size_t batch,
                                                         const CameraModel& camera, CloudFrame frame,
                                                         BackprojectStats* stats) {
  const std::size_t per = static_cast<std::size_t>(camera.width) * camera.height;
  if (depth_bhw.size() != batch * per) {
    std::ostringstream m;
    m << "back-projection: a batch of " << batch << " images of camera '" << camera.name << "' (" << camera.width << "x"
      << camera.height << ") needs " << batch * per << " values, got " << depth_bhw.size();
    throw DepthError(m.str());
  }
  std::vector<PointCloud> out;
  out.reserve(batch);
  for (std::size_t b = 0; b < batch; ++b)
    out.push_back(project(depth_bhw.data() + b * per, nullptr, camera, frame, stats));
  return out;
}

Eigen::Vector2d project_to_pixel(const CameraModel& c, const Eigen::Vector3d& p_C) {
  return {c.fx * p_C.x() / p_C.z() + c.cx, c.fy * p_C.y() / p_C.z() + c.cy};
}

}  // namespace cavla
