#include "cavla_common/json.hpp"

#include "cavla_common/errors.hpp"
#include "cavla_common/rotation.hpp"

namespace cavla {

using nlohmann::json;

json pose_to_json(const Eigen::Isometry3d& X) {
  const Eigen::Quaterniond q = canonical(Eigen::Quaterniond(X.linear()));
  const Eigen::Vector3d p = X.translation();
  return {{"xyz", {p.x(), p.y(), p.z()}}, {"quat_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

namespace {

std::vector<double> numbers(const json& j, const char* key, size_t n, const std::string& what) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_array() || j[key].size() != n) {
    throw InvalidArgument(what + ": '" + key + "' must be a list of " + std::to_string(n) + " numbers");
  }
  std::vector<double> out;
  for (const auto& v : j[key]) {
    // nlohmann writes NaN as null; read it back as NaN so that validation names it.
    if (v.is_null()) {
      out.push_back(std::numeric_limits<double>::quiet_NaN());
    } else if (v.is_number()) {
      out.push_back(v.get<double>());
    } else {
      throw InvalidArgument(what + ": '" + key + "' must hold numbers, found " + v.dump());
    }
  }
  return out;
}

double number(const json& j, const char* key, const std::string& what) {
  if (!j.contains(key)) throw InvalidArgument(what + ": missing field '" + key + "'");
  const json& v = j[key];
  if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!v.is_number()) throw InvalidArgument(what + ": field '" + key + "' must be a number, found " + v.dump());
  return v.get<double>();
}

json condition_args(const Condition& c) {
  json children = json::array();
  for (const auto& child : c.children) children.push_back(to_json(child));
  return children;
}

}  // namespace

Eigen::Isometry3d pose_from_json(const json& j, const std::string& what) {
  const auto p = numbers(j, "xyz", 3, what);
  const auto q = numbers(j, "quat_wxyz", 4, what);
  return make_pose(Eigen::Vector3d(p[0], p[1], p[2]), Eigen::Quaterniond(q[0], q[1], q[2], q[3]), what);
}

json to_json(const CameraModel& c) {
  json j = {{"name", c.name},
            {"width", c.width},
            {"height", c.height},
            {"fx", c.fx},
            {"fy", c.fy},
            {"cx", c.cx},
            {"cy", c.cy},
            {"X_BC", pose_to_json(c.X_BC)},
            {"depth_min_m", c.depth_min_m},
            {"depth_max_m", c.depth_max_m}};
  if (c.X_EC) j["X_EC"] = pose_to_json(*c.X_EC);
  return j;
}

CameraModel camera_from_json(const json& j) {
  if (!j.is_object() || !j.contains("name") || !j["name"].is_string()) {
    throw InvalidArgument("camera: expected an object with a string 'name', found " + j.dump());
  }
  CameraModel c;
  c.name = j["name"].get<std::string>();
  const std::string what = "camera '" + c.name + "'";
  c.width = static_cast<int>(number(j, "width", what));
  c.height = static_cast<int>(number(j, "height", what));
  c.fx = number(j, "fx", what);
  c.fy = number(j, "fy", what);
  c.cx = number(j, "cx", what);
  c.cy = number(j, "cy", what);
  c.depth_min_m = number(j, "depth_min_m", what);
  c.depth_max_m = number(j, "depth_max_m", what);
  c.X_BC = pose_from_json(j.at("X_BC"), what + " X_BC");
  if (j.contains("X_EC")) c.X_EC = pose_from_json(j["X_EC"], what + " X_EC");
  c.validate();
  return c;
}

json to_json(const Condition& c) {
  switch (c.kind) {
    case Condition::Kind::kAtom:
      return {{"predicate", c.predicate}, {"args", c.arguments}};
    case Condition::Kind::kAnd:
      return {{"and", condition_args(c)}};
    case Condition::Kind::kOr:
      return {{"or", condition_args(c)}};
    case Condition::Kind::kNot:
      return {{"not", to_json(c.children.at(0))}};
  }
  return nullptr;
}

json to_json(const TaskSpec& t) {
  json regions = json::array();
  for (const auto& r : t.regions) {
    json jr = {{"name", r.name}, {"local_name", r.local_name}, {"target", r.target}, {"ranges", r.ranges}};
    if (r.yaw_rotation_rad) jr["yaw_rotation_rad"] = *r.yaw_rotation_rad;
    if (r.rgba) jr["rgba"] = *r.rgba;
    regions.push_back(jr);
  }
  auto instances = [](const std::vector<Instance>& list) {
    json out = json::array();
    for (const auto& i : list) out.push_back({{"name", i.name}, {"type", i.type}});
    return out;
  };
  json init = json::array();
  for (const auto& c : t.init) init.push_back(to_json(c));
  json goal_atoms = json::array();
  for (const Condition* a : t.goal.atoms()) goal_atoms.push_back(a->to_string());
  return {{"source", t.source},
          {"problem", t.problem_name},
          {"domain", t.domain},
          {"language", t.language},
          {"requirements", t.requirements},
          {"regions", regions},
          {"fixtures", instances(t.fixtures)},
          {"objects", instances(t.objects)},
          {"obj_of_interest", t.obj_of_interest},
          {"scene_properties", t.scene_properties},
          {"init", init},
          {"goal", to_json(t.goal)},
          {"goal_text", t.goal.to_string()},
          {"goal_atoms", goal_atoms}};
}

}  // namespace cavla
