#include "cavla_roi/cloud_detector.hpp"

#include <cavla_common/config.hpp>
#include <cavla_common/task.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <cmath>
#include <limits>
#include <set>

#include "cloud.hpp"

namespace cavla {

using namespace roi_detail;

AppearanceCatalog AppearanceCatalog::load(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  AppearanceCatalog out;
  auto read = [&](const ConfigNode& n, bool flat) {
    AppearancePrototype p;
    p.type = n.get<std::string>("type");
    p.flat = flat;
    const auto size = n.get<std::vector<double>>("size");
    const auto rgba = n.get<std::vector<double>>("rgba");
    if (size.size() != (flat ? 2u : 3u)) n.fail("size", "needs " + std::string(flat ? "2" : "3") + " extents");
    if (rgba.size() != 4u) n.fail("rgba", "needs 4 values in [0, 1]");
    for (std::size_t k = 0; k < size.size(); ++k) {
      if (!(size[k] > 0.0)) n.fail("size", "extent " + std::to_string(k) + " is " + std::to_string(size[k]));
      p.size_m[static_cast<Eigen::Index>(k)] = static_cast<float>(size[k]);
    }
    for (std::size_t k = 0; k < 3; ++k) {
      if (!(rgba[k] >= 0.0 && rgba[k] <= 1.0))
        n.fail("rgba", "channel " + std::to_string(k) + " is " + std::to_string(rgba[k]));
      p.rgb[static_cast<Eigen::Index>(k)] = static_cast<float>(rgba[k]);
    }
    out.prototypes.push_back(p);
  };
  for (const ConfigNode& n : root.child("objects").elements()) read(n, false);
  if (root.has("areas")) {
    for (const ConfigNode& n : root.child("areas").elements()) read(n, true);
  }
  return out;
}

const AppearancePrototype* AppearanceCatalog::find(const std::string& type) const {
  for (const auto& p : prototypes) {
    if (p.type == type) return &p;
  }
  return nullptr;
}

std::map<std::string, std::string> instance_types(const TaskSpec& task) {
  std::map<std::string, std::string> out;
  for (const auto* list : {&task.objects, &task.fixtures}) {
    for (const Instance& i : *list) out[i.name] = i.type;
  }
  return out;
}

struct PointCloudDetector::Impl {
  AppearanceCatalog catalog;
  CloudDetectorOptions options;
  std::map<std::string, std::string> scene;
  const RobotModel* robot = nullptr;
  std::optional<Eigen::VectorXd> q;
  BackProjector projector;
  std::map<std::string, Eigen::VectorXf> prototype_histograms;
  // The last detect.
  std::optional<Eigen::Vector4f> plane;
  std::vector<Cluster> clusters;
  std::vector<std::string> owner;

  const Eigen::VectorXf& histogram_of(const AppearancePrototype& p) {
    auto it = prototype_histograms.find(p.type);
    if (it == prototype_histograms.end()) {
      it = prototype_histograms
               .emplace(p.type, prototype_histogram(p.rgb, options.histogram_bins, options.histogram_sigma))
               .first;
    }
    return it->second;
  }
};

PointCloudDetector::PointCloudDetector(AppearanceCatalog catalog, CloudDetectorOptions options)
    : impl_(std::make_unique<Impl>()) {
  if (options.cluster_tolerance_m <= 0.0f || options.plane_distance_m <= 0.0f || options.histogram_bins < 2 ||
      options.histogram_sigma <= 0.0f || options.size_tolerance_m <= 0.0f || options.min_cluster_points < 1) {
    throw RoiError("point-cloud detector options: tolerances, bins and sizes must be positive");
  }
  impl_->catalog = std::move(catalog);
  impl_->options = options;
  for (const auto& p : impl_->catalog.prototypes) impl_->histogram_of(p);
}

PointCloudDetector::~PointCloudDetector() = default;

void PointCloudDetector::set_scene(std::map<std::string, std::string> types) { impl_->scene = std::move(types); }

void PointCloudDetector::set_robot(const RobotModel* robot, std::optional<Eigen::VectorXd> q) {
  impl_->robot = robot;
  impl_->q = std::move(q);
}

std::optional<Eigen::Vector4f> PointCloudDetector::table_plane() const { return impl_->plane; }
const std::vector<Cluster>& PointCloudDetector::clusters() const { return impl_->clusters; }
const std::vector<std::string>& PointCloudDetector::cluster_owner() const { return impl_->owner; }
const CloudDetectorOptions& PointCloudDetector::options() const { return impl_->options; }
const AppearanceCatalog& PointCloudDetector::catalog() const { return impl_->catalog; }

std::string PointCloudDetector::type_of(const std::string& instance) const {
  const auto it = impl_->scene.find(instance);
  if (it != impl_->scene.end()) return it->second;
  const auto underscore = instance.find_last_of('_');
  if (underscore != std::string::npos && underscore + 1 < instance.size() &&
      instance.find_first_not_of("0123456789", underscore + 1) == std::string::npos) {
    return instance.substr(0, underscore);
  }
  return instance;
}

double PointCloudDetector::match_cost(const Cluster& c, const AppearancePrototype& p) const {
  const double colour = histogram_distance(c.histogram, impl_->histogram_of(p));
  // Height is what every view of an upright object shows; the footprint seen from one side is
  // between the short side and the diagonal.
  const double height =
      impl_->plane ? static_cast<double>((c.p_B.transpose() * impl_->plane->head<3>()).maxCoeff() + (*impl_->plane)[3])
                   : static_cast<double>(c.max_B.z());
  const double footprint = (c.max_B.head<2>() - c.min_B.head<2>()).maxCoeff();
  const double short_side = std::min(p.size_m.x(), p.size_m.y());
  const double diagonal = p.size_m.head<2>().norm();
  const double footprint_error = footprint < short_side ? 0.0 : std::max(0.0, footprint - diagonal);
  const double size_error = std::abs(height - p.size_m.z()) + footprint_error;
  return 2.0 * colour + size_error / impl_->options.size_tolerance_m;
}

Detections PointCloudDetector::detect(const RgbdFrame& frame, const CameraModel& camera,
                                      const std::vector<std::string>& instances) {
  const CloudDetectorOptions& o = impl_->options;
  // Every asked-for instance must be of a catalog type (a typo would otherwise just be "missing").
  std::vector<const AppearancePrototype*> asked;
  for (const std::string& name : instances) {
    const AppearancePrototype* p = impl_->catalog.find(type_of(name));
    if (p == nullptr)
      throw RoiError("'" + name + "' is of type '" + type_of(name) + "', which the catalog does not have");
    asked.push_back(p);
  }
  const SceneCloud cloud = scene_cloud(impl_->projector, frame, camera, o);
  impl_->clusters.clear();
  impl_->owner.clear();
  impl_->plane.reset();
  Detections out;
  auto none_found = [&](const std::string& reason) {
    out.missing = instances;
    out.warnings.push_back(reason);
    return out;
  };
  if (cloud.p_B.cols() == 0) {
    return none_found("no detections: the point cloud of camera '" + camera.name + "' is empty (" +
                      std::to_string(cloud.stats.valid) + " of " + std::to_string(cloud.stats.pixels) +
                      " pixels had valid depth, none inside the workspace)");
  }
  impl_->plane = fit_table_plane(cloud, o);
  if (!impl_->plane)
    return none_found("no detections: no table plane in the point cloud of camera '" + camera.name + "'");
  const Eigen::Vector4f plane = *impl_->plane;
  std::vector<int> above, on_plane;
  for (int i = 0; i < cloud.p_B.cols(); ++i) {
    const float h = height_above(plane, cloud.p_B.col(i));
    if (std::abs(h) <= o.plane_distance_m) {
      on_plane.push_back(i);
    } else if (h > 0.0f) {
      above.push_back(i);
    }
  }
  if (impl_->robot != nullptr && impl_->q) above = cut_robot(cloud, above, *impl_->robot, *impl_->q, o.robot_margin_m);
  std::vector<std::vector<int>> shown;  // each cluster's points and the plane points under it
  for (const auto& members : euclidean_clusters(cloud, above, o.cluster_tolerance_m, o.min_cluster_points)) {
    impl_->clusters.push_back(make_cluster(cloud, members, o.histogram_bins));
    shown.push_back(with_footprint(cloud, members, on_plane));
  }
  impl_->owner.assign(impl_->clusters.size(), "");

  // Who competes for the clusters: the whole scene when known, else those asked for.
  std::vector<std::string> candidates;
  for (const auto& [name, type] : impl_->scene) {
    const AppearancePrototype* p = impl_->catalog.find(type);
    if (p != nullptr && !p->flat) candidates.push_back(name);
  }
  for (std::size_t k = 0; k < instances.size(); ++k) {
    if (!asked[k]->flat && std::find(candidates.begin(), candidates.end(), instances[k]) == candidates.end()) {
      candidates.push_back(instances[k]);
    }
  }
  // Greedy assignment by increasing cost: with a handful of objects it is the optimum in practice.
  struct Pair {
    double cost;
    std::size_t cluster, candidate;
  };
  std::vector<Pair> pairs;
  for (std::size_t c = 0; c < impl_->clusters.size(); ++c) {
    for (std::size_t k = 0; k < candidates.size(); ++k) {
      const double cost = match_cost(impl_->clusters[c], *impl_->catalog.find(type_of(candidates[k])));
      if (cost <= o.max_match_cost) pairs.push_back({cost, c, k});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.cost < b.cost; });
  std::map<std::string, std::size_t> cluster_of;
  std::set<std::size_t> taken;
  for (const Pair& p : pairs) {
    if (taken.count(p.cluster) || cluster_of.count(candidates[p.candidate])) continue;
    taken.insert(p.cluster);
    cluster_of[candidates[p.candidate]] = p.cluster;
    impl_->owner[p.cluster] = candidates[p.candidate];
  }

  // Flat areas: coloured regions of the plane, the n-th instance of a type taking the n-th largest.
  std::map<std::string, std::vector<Mask>> regions;
  std::map<std::string, std::size_t> used;
  for (std::size_t k = 0; k < instances.size(); ++k) {
    const std::string& name = instances[k];
    if (asked[k]->flat) {
      auto it = regions.find(asked[k]->type);
      if (it == regions.end()) {
        it = regions.emplace(asked[k]->type, coloured_regions(cloud, on_plane, asked[k]->rgb, o)).first;
      }
      const std::size_t n = used[asked[k]->type]++;
      if (n < it->second.size()) {
        Detection d{name, it->second[n], count(it->second[n])};
        out.found.push_back(std::move(d));
      } else {
        out.missing.push_back(name);
      }
      continue;
    }
    const auto it = cluster_of.find(name);
    if (it == cluster_of.end()) {
      out.missing.push_back(name);
      continue;
    }
    Mask m = mask_of(pixels_of(cloud, shown[it->second]), camera.width, camera.height);
    const std::size_t pixels = count(m);
    out.found.push_back(Detection{name, std::move(m), pixels});
  }
  if (impl_->clusters.empty()) {
    out.warnings.push_back("no clusters above the table plane in camera '" + camera.name + "'");
  }
  return out;
}

}  // namespace cavla
