#pragma once
// Private: PointCloud <-> pcl::PointCloud<pcl::PointXYZRGB>.
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "cavla_depth/point_cloud.hpp"

namespace cavla::detail {

inline pcl::PointCloud<pcl::PointXYZRGB>::Ptr to_pcl(const PointCloud& c) {
  auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
  out->resize(static_cast<std::size_t>(c.size()));
  const bool colour = c.has_colour();
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    auto& p = (*out)[static_cast<std::size_t>(i)];
    p.x = c.xyz(0, i);
    p.y = c.xyz(1, i);
    p.z = c.xyz(2, i);
    p.r = colour ? c.rgb(0, i) : 255;
    p.g = colour ? c.rgb(1, i) : 255;
    p.b = colour ? c.rgb(2, i) : 255;
  }
  out->width = static_cast<std::uint32_t>(out->size());
  out->height = 1;
  out->is_dense = true;
  return out;
}

inline PointCloud from_pcl(const pcl::PointCloud<pcl::PointXYZRGB>& c, CloudFrame frame, bool colour) {
  PointCloud out;
  out.frame = frame;
  const Eigen::Index n = static_cast<Eigen::Index>(c.size());
  out.xyz.resize(3, n);
  if (colour) out.rgb.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& p = c[static_cast<std::size_t>(i)];
    out.xyz.col(i) << p.x, p.y, p.z;
    if (colour) out.rgb.col(i) << p.r, p.g, p.b;
  }
  return out;
}

}  // namespace cavla::detail
