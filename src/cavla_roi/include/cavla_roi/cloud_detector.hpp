#pragma once
/// @file cloud_detector.hpp
/// The detector for real cameras: entities found in the metric point cloud, without a learned
/// model. Back-project with cavla_depth, remove the table plane by RANSAC, split the rest by
/// Euclidean clustering, match clusters to entities by appearance (a chromaticity histogram
/// and size prototypes from the object catalog), and project each matched cluster back into
/// the image as its mask. Flat entities (target areas) lie in the table plane, so they are
/// found among the plane's points by colour instead.
///
/// @code
///   const auto catalog = cavla::AppearanceCatalog::load("configs/sim/objects.yaml");
///   cavla::PointCloudDetector detector(catalog);
///   detector.set_scene(cavla::instance_types(task));  // all instances compete for the clusters
///   const cavla::Detections d = detector.detect(frame, camera, {"soda_can_1", "green_area_1"});
/// @endcode

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "cavla_roi/detectors.hpp"

namespace cavla {

struct TaskSpec;

/// What an object type looks like, from the catalog.
struct AppearancePrototype {
  std::string type;
  Eigen::Vector3f rgb = Eigen::Vector3f::Constant(0.5f);  ///< catalog colour, [0, 1]
  Eigen::Vector3f size_m = Eigen::Vector3f::Zero();       ///< full extents, m (z = 0 when flat)
  bool flat = false;                                      ///< an area of the table
};

/// The prototypes of a catalog YAML (configs/sim/objects.yaml's `objects` and `areas`: type,
/// size, rgba; other keys are the simulator's and are ignored).
struct AppearanceCatalog {
  std::vector<AppearancePrototype> prototypes;
  /// Throws ConfigError on a missing or malformed entry.
  static AppearanceCatalog load(const std::string& path);
  const AppearancePrototype* find(const std::string& type) const;
};

/// Every object and fixture instance of a task with its type.
std::map<std::string, std::string> instance_types(const TaskSpec& task);

struct CloudDetectorOptions {
  // --- Workspace (base frame, m): points outside are dropped before anything else.
  Eigen::Vector3f crop_min_m{-0.3f, -0.9f, -0.05f};
  Eigen::Vector3f crop_max_m{1.3f, 0.9f, 0.7f};
  // --- Table plane (RANSAC).
  float plane_distance_m = 0.008f;  ///< inlier band around the plane
  int plane_iterations = 200;
  /// The fitted plane's normal must be within this angle of the base frame's z axis.
  double plane_max_tilt_deg = 20.0;
  // --- Euclidean clustering.
  float cluster_tolerance_m = 0.015f;
  int min_cluster_points = 12;
  // --- Appearance matching.
  int histogram_bins = 16;         ///< per chromaticity axis (r / sum, g / sum)
  float histogram_sigma = 0.03f;   ///< spread of a prototype's chromaticity
  float size_tolerance_m = 0.03f;  ///< a size error of this much costs as much as a poor colour
  double max_match_cost = 1.5;     ///< above this a cluster is not that entity
  // --- Flat areas: plane pixels within this chromaticity distance of the area's colour.
  float area_chroma_distance = 0.06f;
  int area_min_pixels = 12;
  /// Robot capsules inflated by this much are removed from the cloud when a configuration is
  /// given (the arm and a held object touch, and would be one cluster).
  float robot_margin_m = 0.006f;
};

/// One cluster of the cloud above the table, in the base frame.
struct Cluster {
  Eigen::Matrix3Xf p_B;     ///< 3 x n, m
  std::vector<int> pixels;  ///< row-major pixel of each point, the mask
  Eigen::Vector3f centroid_B = Eigen::Vector3f::Zero();
  Eigen::Vector3f min_B = Eigen::Vector3f::Zero(), max_B = Eigen::Vector3f::Zero();
  Eigen::VectorXf histogram;                           ///< chromaticity histogram, sums to 1
  Eigen::Vector3f mean_rgb = Eigen::Vector3f::Zero();  ///< [0, 1]
};

class RobotModel;

/// Entities from the point cloud: see the file comment.
class PointCloudDetector : public Detector {
 public:
  explicit PointCloudDetector(AppearanceCatalog catalog, CloudDetectorOptions options = {});
  ~PointCloudDetector() override;

  /// The scene's instances and types. All of them compete for the clusters, so a cluster goes
  /// to the instance it fits best even when another was asked for. Without it, an instance's
  /// type is its name without the trailing "_<n>" (the LIBERO convention).
  void set_scene(std::map<std::string, std::string> instance_types);
  /// The arm at `q` is cut from the cloud (its capsules, inflated by robot_margin_m); empty to stop.
  void set_robot(const RobotModel* robot, std::optional<Eigen::VectorXd> q);

  /// Throws RoiError on an unknown type, a frame without colour or depth, or a frame from
  /// another camera. An empty cloud gives no detections and a warning with the reason.
  Detections detect(const RgbdFrame& frame, const CameraModel& camera,
                    const std::vector<std::string>& instances) override;
  const char* name() const override { return "point_cloud"; }

  /// The table plane of the last detect (a x + b y + c z + d = 0 in the base frame).
  std::optional<Eigen::Vector4f> table_plane() const;
  /// The clusters of the last detect, and which instance each went to ("" when none).
  const std::vector<Cluster>& clusters() const;
  const std::vector<std::string>& cluster_owner() const;

  /// The matching cost of a cluster for a prototype: chromaticity histogram distance
  /// (1 - Bhattacharyya coefficient) plus the size error in units of size_tolerance_m.
  double match_cost(const Cluster& cluster, const AppearancePrototype& prototype) const;
  const CloudDetectorOptions& options() const;
  std::string type_of(const std::string& instance) const;
  const AppearanceCatalog& catalog() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
