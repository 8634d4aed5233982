#include "cavla_depth/processing.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/crop_box.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cavla_common/config.hpp>
#include <chrono>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>

#include "pcl_convert.hpp"

namespace cavla {

const char* to_string(SamplingMethod m) { return m == SamplingMethod::kRandom ? "random" : "farthest_point"; }

PointCloud filter_cloud(const PointCloud& in, const FilterConfig& config, FilterStats* stats) {
  FilterStats s;
  s.input = static_cast<std::size_t>(in.size());
  auto cloud = detail::to_pcl(in);
  if (config.crop_min_m && config.crop_max_m) {
    pcl::CropBox<pcl::PointXYZRGB> crop;
    crop.setMin(Eigen::Vector4f(config.crop_min_m->x(), config.crop_min_m->y(), config.crop_min_m->z(), 1.0f));
    crop.setMax(Eigen::Vector4f(config.crop_max_m->x(), config.crop_max_m->y(), config.crop_max_m->z(), 1.0f));
    crop.setInputCloud(cloud);
    auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
    crop.filter(*out);
    cloud = out;
  }
  s.after_crop = cloud->size();
  if (config.voxel_m && !cloud->empty()) {
    pcl::VoxelGrid<pcl::PointXYZRGB> grid;
    grid.setLeafSize(*config.voxel_m, *config.voxel_m, *config.voxel_m);
    grid.setInputCloud(cloud);
    auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
    grid.filter(*out);
    cloud = out;
  }
  s.after_voxel = cloud->size();
  if (config.outlier_k && cloud->size() > static_cast<std::size_t>(*config.outlier_k)) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZRGB> sor;
    sor.setMeanK(*config.outlier_k);
    sor.setStddevMulThresh(config.outlier_std);
    sor.setInputCloud(cloud);
    auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
    sor.filter(*out);
    cloud = out;
  }
  s.after_outliers = cloud->size();
  if (config.plane_distance_m && cloud->size() >= 3) {
    pcl::SACSegmentation<pcl::PointXYZRGB> seg;
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(*config.plane_distance_m);
    seg.setMaxIterations(config.plane_iterations);
    seg.setInputCloud(cloud);
    pcl::PointIndices::Ptr inliers(new pcl::PointIndices);
    pcl::ModelCoefficients coefficients;
    seg.segment(*inliers, coefficients);
    if (!inliers->indices.empty() && coefficients.values.size() == 4) {
      s.plane = Eigen::Vector4f(coefficients.values[0], coefficients.values[1], coefficients.values[2],
                                coefficients.values[3]);
      pcl::ExtractIndices<pcl::PointXYZRGB> extract;
      extract.setInputCloud(cloud);
      extract.setIndices(inliers);
      extract.setNegative(true);
      auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGB>>();
      extract.filter(*out);
      cloud = out;
    }
  }
  s.after_plane = cloud->size();
  if (stats) *stats = s;
  return detail::from_pcl(*cloud, in.frame, in.has_colour());
}

SampledCloud sample_points(const PointCloud& cloud, int n, SamplingMethod method, std::uint64_t seed) {
  if (n < 1) throw DepthError("sampling: the number of points must be >= 1, got " + std::to_string(n));
  SampledCloud out;
  const Eigen::Index m = cloud.size();
  out.xyz = Eigen::Matrix3Xf::Zero(3, n);
  if (cloud.has_colour()) out.rgb = Eigen::Matrix<std::uint8_t, 3, Eigen::Dynamic>::Zero(3, n);
  out.distinct_points = std::min<Eigen::Index>(m, n);
  out.has_depth = m > 0;
  if (m == 0) return out;
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Index> pick;
  pick.reserve(static_cast<std::size_t>(out.distinct_points));
  if (m <= n) {
    pick.resize(static_cast<std::size_t>(m));
    std::iota(pick.begin(), pick.end(), Eigen::Index{0});
  } else if (method == SamplingMethod::kRandom) {
    std::vector<Eigen::Index> all(static_cast<std::size_t>(m));
    std::iota(all.begin(), all.end(), Eigen::Index{0});
    for (int k = 0; k < n; ++k) {  // partial Fisher-Yates
      std::uniform_int_distribution<Eigen::Index> u(k, m - 1);
      std::swap(all[static_cast<std::size_t>(k)], all[static_cast<std::size_t>(u(rng))]);
    }
    pick.assign(all.begin(), all.begin() + n);
  } else {
    // Farthest-point sampling: each new point is the one farthest from those already taken.
    // Coordinates as separate arrays and the update and the maximum as separate loops, so that
    // the compiler vectorizes both (this is the depth branch's most expensive step).
    const std::size_t M = static_cast<std::size_t>(m);
    std::vector<float> x(M), y(M), z(M), nearest(M, std::numeric_limits<float>::infinity());
    for (std::size_t i = 0; i < M; ++i) {
      const auto c = static_cast<Eigen::Index>(i);
      x[i] = cloud.xyz(0, c);
      y[i] = cloud.xyz(1, c);
      z[i] = cloud.xyz(2, c);
    }
    auto current = static_cast<std::size_t>(std::uniform_int_distribution<Eigen::Index>(0, m - 1)(rng));
    for (int k = 0; k < n; ++k) {
      pick.push_back(static_cast<Eigen::Index>(current));
      const float cx = x[current], cy = y[current], cz = z[current];
      for (std::size_t i = 0; i < M; ++i) {
        const float dx = x[i] - cx, dy = y[i] - cy, dz = z[i] - cz;
        nearest[i] = std::min(nearest[i], dx * dx + dy * dy + dz * dz);
      }
      // Squared distances are >= 0, so their bit patterns order as the floats do; an integer
      // maximum vectorizes where a float one would need -ffast-math.
      std::uint32_t farthest = 0;
      for (std::size_t i = 0; i < M; ++i) {
        std::uint32_t b;
        std::memcpy(&b, &nearest[i], sizeof b);
        farthest = std::max(farthest, b);
      }
      float f;
      std::memcpy(&f, &farthest, sizeof f);
      current = static_cast<std::size_t>(std::find(nearest.begin(), nearest.end(), f) - nearest.begin());
    }
  }
  for (int k = 0; k < n; ++k) {
    const Eigen::Index i = pick[static_cast<std::size_t>(k) % pick.size()];  // repeat cyclically when short
    out.xyz.col(k) = cloud.xyz.col(i);
    if (cloud.has_colour()) out.rgb.col(k) = cloud.rgb.col(i);
  }
  return out;
}

DepthConfig DepthConfig::load(const std::string& path) { return from_config(ConfigNode::load_file(path)); }

DepthConfig DepthConfig::parse(const std::string& yaml, const std::string& source) {
  return from_config(ConfigNode::parse(yaml, source));
}

DepthConfig DepthConfig::from_config(const ConfigNode& root) {
  DepthConfig c;
  auto vec3 = [](const ConfigNode& n, const std::string& key) {
    const auto v = n.get<std::vector<double>>(key);
    if (v.size() != 3) n.fail(key, "expected [x, y, z] in metres");
    return Eigen::Vector3f(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]));
  };
  if (root.has("crop")) {
    const ConfigNode n = root.child("crop");
    if (n.get<bool>("enabled")) {
      c.filter.crop_min_m = vec3(n, "min_m");
      c.filter.crop_max_m = vec3(n, "max_m");
      if (!((c.filter.crop_max_m->array() > c.filter.crop_min_m->array()).all())) {
        n.fail("max_m", "must exceed min_m on every axis");
      }
    } else {
      n.get_optional<std::vector<double>>("min_m");
      n.get_optional<std::vector<double>>("max_m");
    }
    n.finish();
  }
  if (root.has("voxel")) {
    const ConfigNode n = root.child("voxel");
    const double size = n.get_in<double>("size_m", 1e-4, 1.0);
    if (n.get<bool>("enabled")) c.filter.voxel_m = static_cast<float>(size);
    n.finish();
  }
  if (root.has("outliers")) {
    const ConfigNode n = root.child("outliers");
    const int k = n.get_in<int>("neighbours", 1, 1000);
    c.filter.outlier_std = static_cast<float>(n.get_in<double>("std_ratio", 0.01, 100.0));
    if (n.get<bool>("enabled")) c.filter.outlier_k = k;
    n.finish();
  }
  if (root.has("table_plane")) {
    const ConfigNode n = root.child("table_plane");
    const double d = n.get_in<double>("distance_m", 1e-4, 0.5);
    c.filter.plane_iterations = n.get_in<int>("iterations", 1, 100000);
    if (n.get<bool>("enabled")) c.filter.plane_distance_m = static_cast<float>(d);
    n.finish();
  }
  const ConfigNode s = root.child("sampling");
  c.num_points = s.get_in<int>("num_points", 1, 1 << 20);
  c.sampling = s.get_choice("method", {"farthest_point", "random"}) == "random" ? SamplingMethod::kRandom
                                                                                : SamplingMethod::kFarthestPoint;
  c.colour = s.get<bool>("colour", false);
  c.seed = static_cast<std::uint64_t>(s.get_in<int>("seed", 0, std::numeric_limits<int>::max(), 0));
  s.finish();
  root.finish();
  return c;
}

DepthBranch::DepthBranch(DepthConfig config) : config_(std::move(config)) {}

SampledCloud DepthBranch::process(const RgbdFrame& frame, const CameraModel& camera, BackprojectStats* bp,
                                  FilterStats* filtered, BranchTimes* times) {
  using clock = std::chrono::steady_clock;
  const auto ms = [](clock::time_point a, clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  const auto t0 = clock::now();
  const PointCloud cloud = projector_.backproject(frame, camera, CloudFrame::kBase, bp, config_.colour);
  const auto t1 = clock::now();
  const PointCloud kept = filter_cloud(cloud, config_.filter, filtered);
  const auto t2 = clock::now();
  SampledCloud out = sample_points(kept, config_.num_points, config_.sampling, config_.seed);
  if (times) *times = {ms(t0, t1), ms(t1, t2), ms(t2, clock::now())};
  return out;
}

}  // namespace cavla
