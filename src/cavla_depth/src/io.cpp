#include "cavla_depth/io.hpp"

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <filesystem>

#include "pcl_convert.hpp"

namespace cavla {
namespace {

std::string extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (auto& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

}  // namespace

void write_cloud(const std::string& path, const PointCloud& cloud) {
  const std::string ext = extension(path);
  if (ext != ".pcd" && ext != ".ply") throw DepthError(path + ": unknown point-cloud format (use .pcd or .ply)");
  const auto pc = detail::to_pcl(cloud);
  int rc = 0;
  try {
    if (cloud.has_colour()) {
      rc = ext == ".pcd" ? pcl::io::savePCDFileBinary(path, *pc) : pcl::io::savePLYFileBinary(path, *pc);
    } else {
      pcl::PointCloud<pcl::PointXYZ> xyz;
      pcl::copyPointCloud(*pc, xyz);
      rc = ext == ".pcd" ? pcl::io::savePCDFileBinary(path, xyz) : pcl::io::savePLYFileBinary(path, xyz);
    }
  } catch (const std::exception& e) {  // PCL throws on an unwritable path
    throw DepthError(path + ": could not write the point cloud (" + e.what() + ")");
  }
  if (rc != 0) throw DepthError(path + ": could not write the point cloud");
}

PointCloud read_cloud(const std::string& path, CloudFrame frame) {
  const std::string ext = extension(path);
  pcl::PCLPointCloud2 blob;
  int rc = -1;
  if (ext == ".pcd") rc = pcl::io::loadPCDFile(path, blob);
  if (ext == ".ply") rc = pcl::io::loadPLYFile(path, blob);
  if (rc != 0) throw DepthError(path + ": not a readable .pcd or .ply point cloud");
  bool colour = false;
  for (const auto& f : blob.fields) colour = colour || f.name == "rgb" || f.name == "rgba" || f.name == "red";
  pcl::PointCloud<pcl::PointXYZRGB> pc;
  pcl::fromPCLPointCloud2(blob, pc);
  return detail::from_pcl(pc, frame, colour);
}

}  // namespace cavla
