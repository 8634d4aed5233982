#pragma once
// The point-cloud steps that the detector and the tracker share (private).

#include <Eigen/Core>
#include <cavla_depth/point_cloud.hpp>
#include <optional>
#include <vector>

#include "cavla_roi/cloud_detector.hpp"

namespace cavla::roi_detail {

/// A frame's valid points in the base frame, each with its pixel and colour.
struct SceneCloud {
  Eigen::Matrix3Xf p_B;
  Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic> rgb;
  std::vector<int> pixel;  ///< row-major index of the pixel each point projects back to
  int width = 0, height = 0;
  BackprojectStats stats;
};

/// Back-projects `frame` (depth and colour required), keeps what lies in the crop box, and
/// projects every point back through the camera model to its pixel.
SceneCloud scene_cloud(BackProjector& projector, const RgbdFrame& frame, const CameraModel& camera,
                       const CloudDetectorOptions& options);

/// RANSAC plane whose normal is within the tilt limit of +z, oriented up; empty when none.
std::optional<Eigen::Vector4f> fit_table_plane(const SceneCloud& cloud, const CloudDetectorOptions& options);

/// Signed height of a point above the plane.
inline float height_above(const Eigen::Vector4f& plane, const Eigen::Vector3f& p) {
  return plane.head<3>().dot(p) + plane[3];
}

/// Keeps the indices whose point is not within `margin_m` of a capsule of `robot` at `q`.
std::vector<int> cut_robot(const SceneCloud& cloud, const std::vector<int>& indices, const RobotModel& robot,
                           const Eigen::VectorXd& q, float margin_m);

/// Euclidean clusters (PCL) of the points `indices`; each cluster as indices into the cloud.
std::vector<std::vector<int>> euclidean_clusters(const SceneCloud& cloud, const std::vector<int>& indices,
                                                 float tolerance_m, int min_points);

/// r / (r + g + b) and g / (r + g + b) of a colour.
Eigen::Vector2f chromaticity(const Eigen::Vector3f& rgb);
/// The bin of a colour's chromaticity in a bins x bins histogram (chroma_histogram's index).
int chroma_bin(const Eigen::Vector3f& rgb, int bins);
/// A normalized bins x bins chromaticity histogram of `indices`.
Eigen::VectorXf chroma_histogram(const SceneCloud& cloud, const std::vector<int>& indices, int bins);
/// A prototype colour's histogram: a Gaussian of `sigma` around its chromaticity.
Eigen::VectorXf prototype_histogram(const Eigen::Vector3f& rgb, int bins, float sigma);
/// 1 - Bhattacharyya coefficient, in [0, 1].
double histogram_distance(const Eigen::VectorXf& a, const Eigen::VectorXf& b);

/// The cluster's statistics for `indices`.
Cluster make_cluster(const SceneCloud& cloud, const std::vector<int>& indices, int bins);

/// `cluster` plus the `plane_points` under its footprint (the convex hull of its points seen from
/// above): the band of an object that the plane removal took, and the floor of an open container.
std::vector<int> with_footprint(const SceneCloud& cloud, const std::vector<int>& cluster,
                                const std::vector<int>& plane_points);

/// The pixels of points `indices`.
std::vector<int> pixels_of(const SceneCloud& cloud, const std::vector<int>& indices);

/// The mask of a set of pixels.
Mask mask_of(const std::vector<int>& pixels, int width, int height);

/// The connected regions of plane points whose chromaticity is within the options' distance
/// of `rgb`, largest first, each as a mask. `open_speckle` opens them by a 3 x 3 square first
/// (for a search of the whole table; a tracker that looks only inside an area's box keeps the
/// thin slivers an arm leaves visible).
std::vector<Mask> coloured_regions(const SceneCloud& cloud, const std::vector<int>& plane_points,
                                   const Eigen::Vector3f& rgb, const CloudDetectorOptions& options,
                                   bool open_speckle = true);

/// Throws RoiError unless the frame has depth and colour of the camera's size and comes from it.
void check_frame(const RgbdFrame& frame, const CameraModel& camera);

}  // namespace cavla::roi_detail
