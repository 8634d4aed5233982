#include "cavla_roi/tracker.hpp"

#include <algorithm>
#include <cavla_waypoints/robot_model.hpp>
#include <cmath>
#include <limits>
#include <utility>

#include "cloud.hpp"

namespace cavla {

using namespace roi_detail;

struct EntityTracker::Impl {
  AppearanceCatalog catalog;
  TrackerOptions options;
  BackProjector projector;
  std::optional<Eigen::Vector4f> plane;
  std::vector<Track> tracks;
  std::vector<Eigen::Vector3f> colour;  // per track: the colour its flat regions are found by
  std::vector<std::string> warnings;
  const RobotModel* robot = nullptr;
  std::optional<Eigen::VectorXd> q;

  bool is_flat_point(const SceneCloud& c, int i) const {
    return std::abs(height_above(*plane, c.p_B.col(i))) <= options.cloud.plane_distance_m;
  }
  bool is_above_point(const SceneCloud& c, int i) const {
    return height_above(*plane, c.p_B.col(i)) > options.cloud.plane_distance_m;
  }

  /// Moves the track to the points `indices` of `cloud` (its new mask, box and velocity).
  void place(Track& t, const SceneCloud& cloud, const std::vector<int>& indices, bool first) {
    const Cluster c = make_cluster(cloud, indices, options.cloud.histogram_bins);
    const Eigen::Vector3f centre_before = 0.5f * (t.min_B + t.max_B);
    // Areas of the table do not move: their box stays the first one, so that an arm that hid
    // part of one does not shrink where it is looked for.
    if (first || !t.flat) {
      t.min_B = c.min_B;
      t.max_B = c.max_B;
    }
    const Eigen::Vector3f moved = 0.5f * (t.min_B + t.max_B) - centre_before;
    // Smoothed, so that one noisy box does not throw the next gate off.
    t.velocity_B = first || t.flat ? Eigen::Vector3f::Zero() : Eigen::Vector3f(0.5f * t.velocity_B + 0.5f * moved);
    t.histogram = first ? c.histogram : Eigen::VectorXf(0.8f * t.histogram + 0.2f * c.histogram);
    t.mask = mask_of(c.pixels, cloud.width, cloud.height);
    t.lost_frames = 0;
  }

  /// Gives each point that two objects' tracks chose (`chosen_of`, per track) to one of them. Two
  /// objects that touch, a compound's second set down beside its first, are one cluster of the
  /// cloud, and each track took it whole: both then followed the same mask, and the place's free
  /// spot, measured away from the first object, moved away from where it stood. A point goes to
  /// the track whose colour histogram holds its colour at least twice as strongly as any other's,
  /// else to the track whose predicted box it lies nearest (inside two boxes: the nearer
  /// centre). Areas share their points with the objects standing on them, as before.
  void share_out(const SceneCloud& cloud, std::vector<std::vector<int>>& chosen_of) const {
    std::size_t objects = 0;  // with points this frame: a single task's one object shares nothing
    for (std::size_t k = 0; k < tracks.size(); ++k) objects += !tracks[k].flat && !chosen_of[k].empty() ? 1 : 0;
    if (objects < 2) return;
    std::vector<std::vector<std::size_t>> claims(static_cast<std::size_t>(cloud.p_B.cols()));
    bool shared = false;
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      if (tracks[k].flat) continue;
      for (const int i : chosen_of[k]) {
        auto& c = claims[static_cast<std::size_t>(i)];
        c.push_back(k);
        shared = shared || c.size() > 1;
      }
    }
    if (!shared) return;
    const int bins = options.cloud.histogram_bins;
    const auto box_distance = [&](const Track& t, const Eigen::Vector3f& p) {
      const Eigen::Vector3f lo = t.min_B + t.velocity_B, hi = t.max_B + t.velocity_B;
      return std::make_pair((lo - p).cwiseMax(p - hi).cwiseMax(0.0f).norm(), (0.5f * (lo + hi) - p).norm());
    };
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      if (tracks[k].flat) continue;
      std::vector<int> kept;
      for (const int i : chosen_of[k]) {
        const auto& c = claims[static_cast<std::size_t>(i)];
        if (c.size() < 2) {
          kept.push_back(i);
          continue;
        }
        const int bin = chroma_bin(cloud.rgb.col(i).cast<float>(), bins);
        std::size_t winner = c[0];
        float strongest = -1.0f, runner_up = -1.0f;
        for (const std::size_t j : c) {
          const float v = tracks[j].histogram[bin];
          if (v > strongest) {
            runner_up = strongest;
            strongest = v;
            winner = j;
          } else {
            runner_up = std::max(runner_up, v);
          }
        }
        if (!(strongest > 0.0f && strongest >= 2.0f * runner_up)) {
          const Eigen::Vector3f p = cloud.p_B.col(i);
          winner = *std::min_element(c.begin(), c.end(), [&](std::size_t a, std::size_t b) {
            return box_distance(tracks[a], p) < box_distance(tracks[b], p);
          });
        }
        if (winner == k) kept.push_back(i);
      }
      // What another object's track left of a cluster is no object of its own.
      if (kept.size() < chosen_of[k].size() && kept.size() < static_cast<std::size_t>(options.cloud.min_cluster_points))
        kept.clear();
      chosen_of[k] = std::move(kept);
    }
  }

  /// The cloud's points inside the track's predicted box grown by the gate margin: those in the
  /// table plane, or those above it.
  std::vector<int> gate(const Track& t, const SceneCloud& cloud, bool flat_points) const {
    const float margin =
        t.flat ? options.gate_margin_m
               : std::min(options.max_gate_margin_m, options.gate_margin_m * static_cast<float>(1 + t.lost_frames));
    const Eigen::Vector3f lo = t.min_B + t.velocity_B - Eigen::Vector3f::Constant(margin);
    const Eigen::Vector3f hi = t.max_B + t.velocity_B + Eigen::Vector3f::Constant(margin);
    std::vector<int> out;
    for (int i = 0; i < cloud.p_B.cols(); ++i) {
      const auto p = cloud.p_B.col(i);
      if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
      if (flat_points ? is_flat_point(cloud, i) : is_above_point(cloud, i)) out.push_back(i);
    }
    return out;
  }
};

EntityTracker::EntityTracker(AppearanceCatalog catalog, TrackerOptions options) : impl_(std::make_unique<Impl>()) {
  if (options.gate_margin_m <= 0.0f || options.max_gate_margin_m < options.gate_margin_m ||
      options.max_colour_distance <= 0.0) {
    throw RoiError(
        "tracker options: gate_margin_m and max_colour_distance must be positive, max_gate_margin_m >= gate_margin_m");
  }
  impl_->catalog = std::move(catalog);
  impl_->options = options;
}

EntityTracker::~EntityTracker() = default;

void EntityTracker::set_robot(const RobotModel* robot, std::optional<Eigen::VectorXd> q) {
  impl_->robot = robot;
  impl_->q = std::move(q);
}

const std::vector<Track>& EntityTracker::tracks() const { return impl_->tracks; }
const std::vector<std::string>& EntityTracker::warnings() const { return impl_->warnings; }

bool EntityTracker::start(const RgbdFrame& frame, const CameraModel& camera, const Detections& initial) {
  Impl& m = *impl_;
  m.tracks.clear();
  m.colour.clear();
  m.warnings.clear();
  const SceneCloud cloud = scene_cloud(m.projector, frame, camera, m.options.cloud);
  m.plane = fit_table_plane(cloud, m.options.cloud);
  if (!m.plane) {
    m.warnings.push_back("no table plane in the first frame of camera '" + camera.name + "': nothing is tracked");
    return false;
  }
  for (const Detection& d : initial.found) {
    if (d.mask.width != camera.width || d.mask.height != camera.height) {
      throw RoiError("mask of '" + d.instance + "' is " + std::to_string(d.mask.width) + "x" +
                     std::to_string(d.mask.height) + ", camera '" + camera.name + "' is " +
                     std::to_string(camera.width) + "x" + std::to_string(camera.height));
    }
    std::vector<int> above, flat;
    for (int i = 0; i < cloud.p_B.cols(); ++i) {
      if (!d.mask.data[static_cast<std::size_t>(cloud.pixel[static_cast<std::size_t>(i)])]) continue;
      if (m.is_above_point(cloud, i)) above.push_back(i);
      if (m.is_flat_point(cloud, i)) flat.push_back(i);
    }
    Track t;
    t.instance = d.instance;
    // A mask whose points lie mostly in the table plane is an area of the table.
    t.flat = flat.size() > above.size();
    const std::vector<int>& mine = t.flat ? flat : above;
    if (mine.empty()) {
      m.warnings.push_back("'" + d.instance + "' has no valid depth under its mask: not tracked");
      continue;
    }
    m.place(t, cloud, mine, true);
    Eigen::Vector3f rgb = Eigen::Vector3f::Zero();
    for (const int i : mine) rgb += cloud.rgb.col(i).cast<float>();
    m.colour.push_back(rgb / (255.0f * static_cast<float>(mine.size())));
    m.tracks.push_back(std::move(t));
  }
  return true;
}

Detections EntityTracker::update(const RgbdFrame& frame, const CameraModel& camera) {
  Impl& m = *impl_;
  const CloudDetectorOptions& o = m.options.cloud;
  Detections out;
  if (!m.plane) {
    for (const Track& t : m.tracks) out.missing.push_back(t.instance);
    out.warnings.push_back("the tracker was not started");
    return out;
  }
  const SceneCloud cloud = scene_cloud(m.projector, frame, camera, o);
  std::vector<std::vector<int>> chosen_of(m.tracks.size());
  for (std::size_t k = 0; k < m.tracks.size(); ++k) {
    Track& t = m.tracks[k];
    std::vector<int> gated = m.gate(t, cloud, t.flat);
    std::vector<int>& chosen = chosen_of[k];
    if (t.flat) {
      // Every piece of its colour: an object standing on it or the arm above it splits it.
      CloudDetectorOptions pieces = o;
      pieces.area_min_pixels = 1;
      const std::vector<Mask> regions = coloured_regions(cloud, gated, m.colour[k], pieces, false);
      for (const int i : gated) {
        const auto pixel = static_cast<std::size_t>(cloud.pixel[static_cast<std::size_t>(i)]);
        if (std::any_of(regions.begin(), regions.end(), [&](const Mask& r) { return r.data[pixel] != 0; })) {
          chosen.push_back(i);
        }
      }
    } else {
      if (m.robot != nullptr && m.q) gated = cut_robot(cloud, gated, *m.robot, *m.q, o.robot_margin_m);
      const Eigen::Vector3f predicted = 0.5f * (t.min_B + t.max_B) + t.velocity_B;
      // The nearest cluster of the track's colour, and the fragments of it the arm split off.
      std::vector<Cluster> parts;
      std::vector<std::vector<int>> members;
      for (auto& c : euclidean_clusters(cloud, gated, o.cluster_tolerance_m, o.min_cluster_points)) {
        Cluster cluster = make_cluster(cloud, c, o.histogram_bins);
        if (histogram_distance(cluster.histogram, t.histogram) > m.options.max_colour_distance) continue;
        parts.push_back(std::move(cluster));
        members.push_back(std::move(c));
      }
      if (!parts.empty()) {
        std::size_t best = 0;
        for (std::size_t p = 1; p < parts.size(); ++p) {
          if ((parts[p].centroid_B - predicted).norm() < (parts[best].centroid_B - predicted).norm()) best = p;
        }
        const float reach = 3.0f * o.cluster_tolerance_m;
        for (std::size_t p = 0; p < parts.size(); ++p) {
          const bool near = ((parts[p].min_B - parts[best].max_B).array() <= reach).all() &&
                            ((parts[best].min_B - parts[p].max_B).array() <= reach).all();
          if (p == best || near) chosen.insert(chosen.end(), members[p].begin(), members[p].end());
        }
      }
    }
  }
  // Each object's own points first, then the plane under those that stand on the table (its
  // hull would take in the gap to a neighbour), then the plane points two hulls share.
  m.share_out(cloud, chosen_of);
  for (std::size_t k = 0; k < m.tracks.size(); ++k) {
    std::vector<int>& chosen = chosen_of[k];
    if (m.tracks[k].flat || chosen.empty()) continue;
    // Only an object that stands on the table hides the plane under it; a lifted one does not.
    float lowest = std::numeric_limits<float>::infinity();
    for (const int i : chosen) lowest = std::min(lowest, height_above(*m.plane, cloud.p_B.col(i)));
    if (lowest <= 2.0f * o.plane_distance_m + o.cluster_tolerance_m) {
      chosen = with_footprint(cloud, chosen, m.gate(m.tracks[k], cloud, true));
    }
  }
  m.share_out(cloud, chosen_of);
  for (std::size_t k = 0; k < m.tracks.size(); ++k) {
    Track& t = m.tracks[k];
    const std::vector<int>& chosen = chosen_of[k];
    if (chosen.empty()) {
      ++t.lost_frames;
      t.mask = Mask(camera.width, camera.height, 1, 0);
      t.velocity_B *= 0.5f;  // a lost object most likely stopped (or is hidden where it was)
      out.missing.push_back(t.instance);
      continue;
    }
    m.place(t, cloud, chosen, false);
    out.found.push_back(Detection{t.instance, t.mask, count(t.mask)});
  }
  return out;
}

ViewHold::ViewHold(ViewHoldOptions options) : options_(options) {
  if (!(options.in_front_m > 0.0f) || !(options.hidden_share >= 0.0 && options.hidden_share < 1.0) ||
      !(options.moved_share > 0.0 && options.moved_share <= 1.0)) {
    throw RoiError("view hold options: in_front_m must be positive, hidden_share in [0, 1), moved_share in (0, 1]");
  }
}

ViewHold::State ViewHold::update(const Mask* mask, const Image<float>& depth_m) {
  const auto size = [](const auto& image) { return std::to_string(image.width) + "x" + std::to_string(image.height); };
  if (mask != nullptr && (mask->width != depth_m.width || mask->height != depth_m.height)) {
    throw RoiError("view hold: the mask is " + size(*mask) + ", the depth image " + size(depth_m));
  }
  if (!mask_.empty() && (mask_.width != depth_m.width || mask_.height != depth_m.height)) {
    throw RoiError("view hold: the held view is " + size(mask_) + ", this frame's depth image " + size(depth_m));
  }
  const bool found = mask != nullptr && count(*mask) > 0;
  const auto take = [&] {
    mask_ = *mask;
    depth_m_ = Image<float>(depth_m.width, depth_m.height, 1, 0.0f);
    for (std::size_t i = 0; i < mask_.data.size(); ++i) {
      if (mask_.data[i] != 0 && std::isfinite(depth_m.data[i]) && depth_m.data[i] > 0.0f) {
        depth_m_.data[i] = depth_m.data[i];
      } else {
        mask_.data[i] = 0;  // a pixel without depth says nothing of the object
      }
    }
    return State::kSeen;
  };
  const auto gone = [&] {
    mask_ = Mask();
    depth_m_ = Image<float>();
    return State::kGone;
  };
  if (mask_.empty()) return found ? take() : gone();
  std::size_t pixels = 0, in_front = 0, behind = 0;
  for (std::size_t i = 0; i < mask_.data.size(); ++i) {
    if (mask_.data[i] == 0) continue;
    ++pixels;
    const float now = depth_m.data[i], then = depth_m_.data[i];
    if (!std::isfinite(now) || now <= 0.0f || now > then + options_.in_front_m) {
      ++behind;
    } else if (now < then - options_.in_front_m) {
      ++in_front;
    }
  }
  const auto share = [&](std::size_t n) { return static_cast<double>(n) / static_cast<double>(pixels); };
  if (pixels == 0 || share(behind) >= options_.moved_share) return found ? take() : gone();
  if (share(in_front) > options_.hidden_share || !found) return State::kHeld;
  return take();
}

const char* to_string(ViewHold::State s) {
  switch (s) {
    case ViewHold::State::kSeen:
      return "seen";
    case ViewHold::State::kHeld:
      return "held";
    case ViewHold::State::kGone:
      return "gone";
  }
  return "unknown";
}

}  // namespace cavla
