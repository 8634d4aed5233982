#include "task_roi.hpp"

#include <cavla_common/errors.hpp>

#include <algorithm>
#include <chrono>

namespace cavla::cli {
namespace {

bool contains(const std::vector<std::string>& list, const std::string& name) {
  return std::find(list.begin(), list.end(), name) != list.end();
}

}  // namespace

std::string entity_instance(const Entity& x, const TaskSpec& task) {
  if (task.find_object(x.instance) != nullptr || task.find_fixture(x.instance) != nullptr) return x.instance;
  std::string name = x.instance;
  for (const auto* instances : {&task.objects, &task.fixtures}) {
    for (const auto& i : *instances) {
      if (name.rfind(i.name + "_", 0) == 0) name = i.name;
    }
  }
  return name;
}

std::vector<std::string> entity_instances(const Entities& e, const TaskSpec& task) {
  std::vector<std::string> out;
  for (const auto* list : {&e.objects, &e.locations}) {
    for (const Entity& x : *list) {
      std::string name = entity_instance(x, task);
      if (std::find(out.begin(), out.end(), name) == out.end()) out.push_back(std::move(name));
    }
  }
  return out;
}

EntityPosition entity_position_from(const std::string& name) {
  if (name == "top_centre") return EntityPosition::kTopCentre;
  if (name == "mean") return EntityPosition::kMean;
  throw InvalidArgument("entity_position must be top_centre or mean, got '" + name + "'");
}

std::vector<std::optional<Eigen::Vector3f>> entity_positions_B(
    const Detections& d, const std::vector<std::string>& names, const Image<float>& depth, const CameraModel& camera,
    EntityPosition how, const std::vector<std::string>& places, const std::vector<std::string>& occupants) {
  std::vector<const Mask*> taken;
  for (const Detection& x : d.found) {
    if (contains(occupants, x.instance)) taken.push_back(&x.mask);
  }
  std::vector<std::optional<Eigen::Vector3f>> out;
  for (const std::string& name : names) {
    const auto it =
        std::find_if(d.found.begin(), d.found.end(), [&](const Detection& x) { return x.instance == name; });
    if (it == d.found.end()) {
      out.emplace_back();
    } else if (how == EntityPosition::kMean) {
      out.push_back(mask_centroid_B(depth, camera, it->mask));
    } else if (contains(places, name)) {
      out.push_back(free_place_B(depth, camera, it->mask, taken));
    } else {
      out.push_back(mask_top_centre_B(depth, camera, it->mask));
    }
  }
  return out;
}

TaskRoi::TaskRoi(const AppearanceCatalog& catalog, const RobotModel& robot, std::vector<std::string> names,
                 std::map<std::string, std::string> types, RoiOptions options)
    : catalog_(catalog),
      robot_(robot),
      names_(std::move(names)),
      types_(std::move(types)),
      options_(options),
      tracker_(catalog) {}

TaskRoi::Step TaskRoi::step(const RgbdFrame& frame, const CameraModel& camera,
                            const std::optional<Eigen::VectorXd>& q) {
  Step s;
  const auto t0 = std::chrono::steady_clock::now();
  if (!started_) {
    PointCloudDetector detector(catalog_);
    detector.set_scene(types_);
    detector.set_robot(&robot_, q);
    s.detections = detector.detect(frame, camera, names_);
    started_ = tracker_.start(frame, camera, s.detections);
    for (const auto& w : tracker_.warnings()) s.detections.warnings.push_back(w);
  } else {
    tracker_.set_robot(&robot_, q);
    s.detections = tracker_.update(frame, camera);
  }
  s.track_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::vector<const Mask*> parts;
  for (const Detection& d : s.detections.found) parts.push_back(&d.mask);
  Mask gripper;
  if (q) {
    gripper = gripper_mask(robot_, *q, camera);
    parts.push_back(&gripper);
  }
  s.roi = make_roi_mask(camera.width, camera.height, parts, options_);
  if (!focus_.empty()) {
    std::vector<const Mask*> focused;
    for (const Detection& d : s.detections.found) {
      if (contains(focus_, d.instance)) focused.push_back(&d.mask);
    }
    if (q) focused.push_back(&gripper);
    s.focus_roi = make_roi_mask(camera.width, camera.height, focused, options_);
  }
  std::vector<std::string> occupants;  // the objects outside a compound's current motion
  for (const std::string& name : names_) {
    if (!focus_.empty() && !contains(focus_, name) && !contains(places_, name)) occupants.push_back(name);
  }
  HeldViews views =
      hold_views(s.detections, frame.depth, held_names(names_, places_, occupants, hold_every_object_), holds_);
  s.aside_depth_m = std::move(views.depth_m);
  s.held = std::move(views.held);
  for (const Detection& d : views.scene.found) {
    if (!contains(occupants, d.instance)) continue;
    if (!s.aside) s.aside = Mask(d.mask.width, d.mask.height, 1, 0);
    for (std::size_t i = 0; i < d.mask.data.size(); ++i) s.aside->data[i] |= d.mask.data[i];
  }
  s.entity_positions_B = entity_positions_B(views.scene, names_, s.aside_depth_m ? *s.aside_depth_m : frame.depth,
                                            camera, entity_position_, places_, occupants);
  return s;
}

std::vector<std::string> held_names(const std::vector<std::string>& names, const std::vector<std::string>& places,
                                    const std::vector<std::string>& occupants, bool every_object) {
  std::vector<std::string> out;
  for (const std::string& name : names) {
    if (contains(occupants, name) || (every_object && !contains(places, name))) out.push_back(name);
  }
  return out;
}

HeldViews hold_views(const Detections& d, const Image<float>& depth_m, const std::vector<std::string>& names,
                     std::map<std::string, ViewHold>& holds) {
  for (auto it = holds.begin(); it != holds.end();) it = contains(names, it->first) ? std::next(it) : holds.erase(it);
  HeldViews out{d, std::nullopt, {}};
  Detections& scene = out.scene;
  if (names.empty()) return out;
  // What is found and not held (the focus: the object carried in front) keeps its own pixels
  // and depth; a held view shows only what lies behind everything else.
  Mask others(depth_m.width, depth_m.height, 1, 0);
  for (const Detection& x : scene.found) {
    if (contains(names, x.instance)) continue;
    for (std::size_t i = 0; i < x.mask.data.size(); ++i) others.data[i] |= x.mask.data[i];
  }
  for (const std::string& name : names) {
    auto found =
        std::find_if(scene.found.begin(), scene.found.end(), [&](const Detection& x) { return x.instance == name; });
    ViewHold& hold = holds.try_emplace(name).first->second;
    if (hold.update(found != scene.found.end() ? &found->mask : nullptr, depth_m) != ViewHold::State::kHeld) continue;
    if (!out.depth_m) out.depth_m = depth_m;
    Mask mask = hold.mask();
    for (std::size_t i = 0; i < mask.data.size(); ++i) {
      if (mask.data[i] == 0) continue;
      if (others.data[i] != 0) {
        mask.data[i] = 0;
      } else {
        out.depth_m->data[i] = hold.depth_m().data[i];
      }
    }
    if (found != scene.found.end()) {
      found->mask = std::move(mask);
      found->pixels = count(found->mask);
    } else {
      const std::size_t pixels = count(mask);
      scene.found.push_back(Detection{name, std::move(mask), pixels});
    }
    out.held.push_back(name);
  }
  return out;
}

}  // namespace cavla::cli
