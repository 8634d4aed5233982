#pragma once
/// @file point_cloud.hpp
/// Metric point clouds from depth images, and what back-projection dropped.
///
/// @code
///   cavla::BackProjector projector;                       // caches one ray table per camera
///   cavla::BackprojectStats stats;
///   const cavla::PointCloud cloud = projector.backproject(frame, camera, cavla::CloudFrame::kBase, &stats);
///   // cloud.xyz is 3 x N in metres, in the base frame (X_BC applied)
/// @endcode

#include <Eigen/Core>
#include <cavla_common/errors.hpp>
#include <cavla_common/types.hpp>
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace cavla {

/// Bad input to the depth package (sizes, intrinsics, options).
class DepthError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

enum class CloudFrame {
  kCamera,  ///< camera frame C (OpenCV: x right, y down, z forward)
  kBase,    ///< robot base frame B, through the camera's X_BC
};

/// Points in metres, one column each, with optional colour.
struct PointCloud {
  Eigen::Matrix3Xf xyz;                                ///< 3 x N, m
  Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic> rgb;  ///< 3 x N, or empty when colour is not carried
  CloudFrame frame = CloudFrame::kBase;

  Eigen::Index size() const { return xyz.cols(); }
  bool empty() const { return xyz.cols() == 0; }
  bool has_colour() const { return rgb.cols() == xyz.cols() && rgb.cols() > 0; }
};

/// Pixels that gave no point, by reason. valid + the rest = pixels.
struct BackprojectStats {
  std::size_t pixels = 0;
  std::size_t valid = 0;
  std::size_t zero = 0;          ///< depth exactly 0 (the renderer's and ROS's "no return")
  std::size_t not_finite = 0;    ///< NaN or infinite
  std::size_t negative = 0;      ///< below 0
  std::size_t out_of_range = 0;  ///< outside the camera's [depth_min_m, depth_max_m]

  BackprojectStats& operator+=(const BackprojectStats& o);
};

/// Back-projection Z = D, X = (u - cx) / fx * Z, Y = (v - cy) / fy * Z, per camera model.
/// Ray tables (the (u - cx) / fx and (v - cy) / fy of every pixel) are computed once per
/// camera and size, so each image costs a multiply per coordinate and the compaction.
class BackProjector {
 public:
  /// One depth image (H x W, metres). `rgb` (H x W x 3), when given, is carried as colour.
  /// Throws DepthError when the image and the camera's resolution differ (naming both) or the
  /// camera's intrinsics are invalid.
  PointCloud backproject(const Image<float>& depth, const CameraModel& camera, CloudFrame frame,
                         BackprojectStats* stats = nullptr, const Image<std::uint8_t>* rgb = nullptr);
  /// A frame's depth (and colour when `with_colour`).
  PointCloud backproject(const RgbdFrame& frame, const CameraModel& camera, CloudFrame out_frame,
                         BackprojectStats* stats = nullptr, bool with_colour = false);
  /// A batch B x H x W of one camera (an episode's `obs/<camera>_depth`), one cloud per image.
  std::vector<PointCloud> backproject_batch(const std::vector<float>& depth_bhw, std::size_t batch,
                                            const CameraModel& camera, CloudFrame frame,
                                            BackprojectStats* stats = nullptr);

 private:
  struct Rays {
    Eigen::ArrayXf x, y;  ///< per pixel, row-major
  };
  const Rays& rays(const CameraModel& camera);
  PointCloud project(const float* depth, const std::uint8_t* rgb, const CameraModel& camera, CloudFrame frame,
                     BackprojectStats* stats);
  std::map<std::string, Rays> rays_;  // by a key of name, size and intrinsics
};

/// The pixel (u, v) a point of the camera frame projects to: the inverse of back-projection.
Eigen::Vector2d project_to_pixel(const CameraModel& camera, const Eigen::Vector3d& p_C);

}  // namespace cavla
