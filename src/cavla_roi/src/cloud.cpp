#include "cloud.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <cavla_waypoints/robot_model.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace cavla::roi_detail {

namespace {

std::string size_of(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const SceneCloud& cloud, const std::vector<int>& indices) {
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  out->points.resize(indices.size());
  for (std::size_t k = 0; k < indices.size(); ++k) {
    const auto p = cloud.p_B.col(indices[k]);
    out->points[k] = pcl::PointXYZ(p.x(), p.y(), p.z());
  }
  out->width = static_cast<std::uint32_t>(indices.size());
  out->height = 1;
  return out;
}

double distance_to_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

}  // namespace

void check_frame(const RgbdFrame& frame, const CameraModel& camera) {
  if (!frame.camera.empty() && frame.camera != camera.name) {
    throw RoiError("frame is from camera '" + frame.camera + "', but the camera model is '" + camera.name + "'");
  }
  if (frame.depth.empty()) throw RoiError("frame of camera '" + camera.name + "' has no depth");
  if (frame.rgb.empty() || frame.rgb.channels != 3) {
    throw RoiError("frame of camera '" + camera.name + "' has no 3-channel colour image");
  }
  if (frame.rgb.width != camera.width || frame.rgb.height != camera.height) {
    throw RoiError("colour image is " + size_of(frame.rgb.width, frame.rgb.height) + ", camera '" + camera.name +
                   "' is " + size_of(camera.width, camera.height));
  }
}

SceneCloud scene_cloud(BackProjector& projector, const RgbdFrame& frame, const CameraModel& camera,
                       const CloudDetectorOptions& options) {
  check_frame(frame, camera);
  SceneCloud out;
  out.width = camera.width;
  out.height = camera.height;
  const PointCloud c = projector.backproject(frame, camera, CloudFrame::kCamera, &out.stats, true);
  const Eigen::Affine3f X_BC = camera.X_BC.cast<float>();
  out.p_B.resize(3, c.size());
  out.rgb.resize(3, c.size());
  out.pixel.resize(static_cast<std::size_t>(c.size()));
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    const Eigen::Vector3f p_C = c.xyz.col(i);
    const Eigen::Vector3f p_B = X_BC * p_C;
    if ((p_B.array() < options.crop_min_m.array()).any() || (p_B.array() > options.crop_max_m.array()).any()) {
      continue;
    }
    // The inverse of back-projection (cavla_depth's camera model): the pixel this point shows.
    const Eigen::Vector2d uv = project_to_pixel(camera, p_C.cast<double>());
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
    out.p_B.col(n) = p_B;
    out.rgb.col(n) = c.rgb.col(i);
    out.pixel[static_cast<std::size_t>(n)] = v * camera.width + u;
    ++n;
  }
  out.p_B.conservativeResize(3, n);
  out.rgb.conservativeResize(3, n);
  out.pixel.resize(static_cast<std::size_t>(n));
  return out;
}

std::optional<Eigen::Vector4f> fit_table_plane(const SceneCloud& cloud, const CloudDetectorOptions& options) {
  if (cloud.p_B.cols() < 3) return std::nullopt;
  // RANSAC on every k-th point: the plane is most of the image, so a few thousand points fix it.
  const int stride = std::max<int>(1, static_cast<int>(cloud.p_B.cols() / 4000));
  std::vector<int> sub;
  for (int i = 0; i < cloud.p_B.cols(); i += stride) sub.push_back(i);
  const auto pts = to_pcl(cloud, sub);
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PERPENDICULAR_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setAxis(Eigen::Vector3f::UnitZ());
  seg.setEpsAngle(static_cast<float>(options.plane_max_tilt_deg * M_PI / 180.0));
  seg.setDistanceThreshold(options.plane_distance_m);
  seg.setMaxIterations(options.plane_iterations);
  seg.setInputCloud(pts);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coefficients;
  seg.segment(inliers, coefficients);
  if (inliers.indices.size() < 3 || coefficients.values.size() != 4) return std::nullopt;
  Eigen::Vector4f plane(coefficients.values[0], coefficients.values[1], coefficients.values[2], coefficients.values[3]);
  plane /= plane.head<3>().norm();
  if (plane.z() < 0.0f) plane = -plane;  // heights above the table are positive
  return plane;
}

std::vector<int> cut_robot(const SceneCloud& cloud, const std::vector<int>& indices, const RobotModel& robot,
                           const Eigen::VectorXd& q, float margin_m) {
  const std::vector<PlacedCapsule> capsules = robot.placed_capsules(q);
  std::vector<int> kept;
  kept.reserve(indices.size());
  for (const int i : indices) {
    const Eigen::Vector3d p = cloud.p_B.col(i).cast<double>();
    bool on_robot = false;
    for (const PlacedCapsule& c : capsules) {
      if (distance_to_segment(p, c.a_B, c.b_B) <= c.radius_m + margin_m) {
        on_robot = true;
        break;
      }
    }
    if (!on_robot) kept.push_back(i);
  }
  return kept;
}

std::vector<std::vector<int>> euclidean_clusters(const SceneCloud& cloud, const std::vector<int>& indices,
                                                 float tolerance_m, int min_points) {
  std::vector<std::vector<int>> out;
  if (static_cast<int>(indices.size()) < min_points || indices.empty()) return out;
  const auto pts = to_pcl(cloud, indices);
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  tree->setInputCloud(pts);
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(tolerance_m);
  ec.setMinClusterSize(min_points);
  ec.setMaxClusterSize(static_cast<int>(indices.size()));
  ec.setSearchMethod(tree);
  ec.setInputCloud(pts);
  std::vector<pcl::PointIndices> clusters;
  ec.extract(clusters);
  for (const pcl::PointIndices& c : clusters) {
    std::vector<int> members;
    members.reserve(c.indices.size());
    for (const int k : c.indices) members.push_back(indices[static_cast<std::size_t>(k)]);
    out.push_back(std::move(members));
  }
  return out;
}

Eigen::Vector2f chromaticity(const Eigen::Vector3f& rgb) {
  const float s = rgb.sum();
  if (s <= 1e-6f) return Eigen::Vector2f::Constant(1.0f / 3.0f);
  return Eigen::Vector2f(rgb.x() / s, rgb.y() / s);
}

namespace {
int bin_of(float c, int bins) { return std::clamp(static_cast<int>(c * static_cast<float>(bins)), 0, bins - 1); }
}  // namespace

int chroma_bin(const Eigen::Vector3f& rgb, int bins) {
  const Eigen::Vector2f c = chromaticity(rgb);
  return bin_of(c.x(), bins) * bins + bin_of(c.y(), bins);
}

Eigen::VectorXf chroma_histogram(const SceneCloud& cloud, const std::vector<int>& indices, int bins) {
  Eigen::VectorXf h = Eigen::VectorXf::Zero(bins * bins);
  for (const int i : indices) h[chroma_bin(cloud.rgb.col(i).cast<float>(), bins)] += 1.0f;
  const float total = h.sum();
  if (total > 0.0f) h /= total;
  return h;
}

Eigen::VectorXf prototype_histogram(const Eigen::Vector3f& rgb, int bins, float sigma) {
  const Eigen::Vector2f c = chromaticity(rgb);
  Eigen::VectorXf h(bins * bins);
  for (int a = 0; a < bins; ++a) {
    for (int b = 0; b < bins; ++b) {
      const Eigen::Vector2f centre((a + 0.5f) / bins, (b + 0.5f) / bins);
      h[a * bins + b] = std::exp(-0.5f * (centre - c).squaredNorm() / (sigma * sigma));
    }
  }
  const float total = h.sum();
  if (total > 0.0f) h /= total;
  return h;
}

double histogram_distance(const Eigen::VectorXf& a, const Eigen::VectorXf& b) {
  const double bc = (a.array() * b.array()).sqrt().sum();
  return std::clamp(1.0 - bc, 0.0, 1.0);
}

Cluster make_cluster(const SceneCloud& cloud, const std::vector<int>& indices, int bins) {
  Cluster c;
  c.p_B.resize(3, static_cast<Eigen::Index>(indices.size()));
  c.pixels = pixels_of(cloud, indices);
  Eigen::Vector3f rgb_sum = Eigen::Vector3f::Zero();
  for (std::size_t k = 0; k < indices.size(); ++k) {
    c.p_B.col(static_cast<Eigen::Index>(k)) = cloud.p_B.col(indices[k]);
    rgb_sum += cloud.rgb.col(indices[k]).cast<float>();
  }
  if (!indices.empty()) {
    c.centroid_B = c.p_B.rowwise().mean();
    c.min_B = c.p_B.rowwise().minCoeff();
    c.max_B = c.p_B.rowwise().maxCoeff();
    c.mean_rgb = rgb_sum / (255.0f * static_cast<float>(indices.size()));
  }
  c.histogram = chroma_histogram(cloud, indices, bins);
  return c;
}

std::vector<int> with_footprint(const SceneCloud& cloud, const std::vector<int>& cluster,
                                const std::vector<int>& plane_points) {
  if (cluster.size() < 3) return cluster;
  std::vector<cv::Point2f> xy, hull;
  xy.reserve(cluster.size());
  for (const int i : cluster) xy.emplace_back(cloud.p_B(0, i), cloud.p_B(1, i));
  cv::convexHull(xy, hull);
  const cv::Rect2f box = cv::boundingRect(hull);
  std::vector<int> out = cluster;
  for (const int i : plane_points) {
    const cv::Point2f p(cloud.p_B(0, i), cloud.p_B(1, i));
    if (p.x < box.x || p.y < box.y || p.x > box.x + box.width || p.y > box.y + box.height) continue;
    if (cv::pointPolygonTest(hull, p, false) >= 0.0) out.push_back(i);
  }
  return out;
}

std::vector<int> pixels_of(const SceneCloud& cloud, const std::vector<int>& indices) {
  std::vector<int> out;
  out.reserve(indices.size());
  for (const int i : indices) out.push_back(cloud.pixel[static_cast<std::size_t>(i)]);
  return out;
}

Mask mask_of(const std::vector<int>& pixels, int width, int height) {
  Mask m(width, height, 1, 0);
  for (const int p : pixels) m.data[static_cast<std::size_t>(p)] = 1;
  return m;
}

std::vector<Mask> coloured_regions(const SceneCloud& cloud, const std::vector<int>& plane_points,
                                   const Eigen::Vector3f& rgb, const CloudDetectorOptions& options, bool open_speckle) {
  const Eigen::Vector2f target = chromaticity(rgb);
  cv::Mat hit(cloud.height, cloud.width, CV_8UC1, cv::Scalar(0));
  for (const int i : plane_points) {
    const Eigen::Vector2f c = chromaticity(cloud.rgb.col(i).cast<float>());
    if ((c - target).norm() <= options.area_chroma_distance) {
      const int p = cloud.pixel[static_cast<std::size_t>(i)];
      hit.at<std::uint8_t>(p / cloud.width, p % cloud.width) = 1;
    }
  }
  if (open_speckle)
    cv::morphologyEx(hit, hit, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(hit, labels, stats, centroids, 8, CV_32S);
  std::vector<std::pair<int, int>> by_area;  // (pixels, label)
  for (int l = 1; l < n; ++l) {
    const int area = stats.at<int>(l, cv::CC_STAT_AREA);
    if (area >= options.area_min_pixels) by_area.emplace_back(area, l);
  }
  std::sort(by_area.rbegin(), by_area.rend());
  std::vector<Mask> out;
  for (const auto& [area, label] : by_area) {
    Mask m(cloud.width, cloud.height, 1, 0);
    for (int v = 0; v < cloud.height; ++v) {
      for (int u = 0; u < cloud.width; ++u) m.at(v, u) = labels.at<int>(v, u) == label ? 1 : 0;
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace cavla::roi_detail
