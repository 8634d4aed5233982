#pragma once
/// @file io.hpp
/// Point clouds to files other tools open: PCD (binary, PCL's format) and PLY (binary), with
/// colour when the cloud carries it.

#include <string>

#include "cavla_depth/point_cloud.hpp"

namespace cavla {

/// Writes `cloud` as PCD or PLY, chosen by the extension (.pcd, .ply). Throws DepthError on
/// another extension or a write failure.
void write_cloud(const std::string& path, const PointCloud& cloud);
/// Reads a PCD or PLY file written by write_cloud (or any XYZ / XYZRGB cloud).
PointCloud read_cloud(const std::string& path, CloudFrame frame = CloudFrame::kBase);

}  // namespace cavla
