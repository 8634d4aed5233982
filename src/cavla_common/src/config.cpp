#include "cavla_common/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>
#include <sstream>

#include "cavla_common/errors.hpp"
#include "cavla_common/rotation.hpp"

namespace cavla {

struct ConfigNode::Impl {
  std::string file;
  std::set<std::string> read_keys;  // full key paths that a loader asked for
};

namespace {

const YAML::Node& yaml(const std::shared_ptr<void>& p) { return *static_cast<const YAML::Node*>(p.get()); }

std::shared_ptr<void> hold(const YAML::Node& n) { return std::make_shared<YAML::Node>(n); }

std::string position(const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  if (m.line < 0) return "";
  return ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1);
}

std::string show(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "null";
}

template <typename T>
const char* type_name();
template <>
const char* type_name<double>() {
  return "a number";
}
template <>
const char* type_name<int>() {
  return "an integer";
}
template <>
const char* type_name<bool>() {
  return "true or false";
}
template <>
const char* type_name<std::string>() {
  return "a string";
}
template <>
const char* type_name<std::vector<double>>() {
  return "a list of numbers";
}
template <>
const char* type_name<std::vector<int>>() {
  return "a list of integers";
}
template <>
const char* type_name<std::vector<std::string>>() {
  return "a list of strings";
}

template <typename T>
bool convert_scalar(const YAML::Node& n, T& out) {
  if (!n.IsScalar()) return false;
  try {
    out = n.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

template <typename T>
bool convert(const YAML::Node& n, T& out) {
  return convert_scalar(n, out);
}

template <typename E>
bool convert(const YAML::Node& n, std::vector<E>& out) {
  if (!n.IsSequence()) return false;
  out.clear();
  for (const auto& item : n) {
    E e{};
    if (!convert_scalar(item, e)) return false;
    out.push_back(e);
  }
  return true;
}

template <typename T>
bool is_nan(const T&) {
  return false;
}
bool is_nan(double v) { return std::isnan(v); }
bool is_nan(const std::vector<double>& v) {
  for (double x : v) {
    if (std::isnan(x)) return true;
  }
  return false;
}

}  // namespace

ConfigNode::ConfigNode(std::shared_ptr<Impl> impl, std::shared_ptr<void> node, std::string path)
    : impl_(std::move(impl)), node_(std::move(node)), path_(std::move(path)) {}

ConfigNode ConfigNode::parse(const std::string& text, const std::string& source) {
  auto impl = std::make_shared<Impl>();
  impl->file = source;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(source + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                      ": YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) throw ConfigError(source + ": the top level must be a map of keys");
  return ConfigNode(impl, hold(root), "");
}

ConfigNode ConfigNode::load_file(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot read config file");
  } catch (const YAML::ParserException& e) {
    throw ConfigError(path + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                      ": YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) throw ConfigError(path + ": the top level must be a map of keys");
  auto impl = std::make_shared<Impl>();
  impl->file = path;
  return ConfigNode(impl, hold(root), "");
}

const std::string& ConfigNode::file() const { return impl_->file; }

std::string ConfigNode::key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

void ConfigNode::fail(const std::string& key, const std::string& message) const {
  const YAML::Node& n = yaml(node_);
  std::string where = position(n);
  if (n.IsMap() && n[key]) where = position(n[key]);
  throw ConfigError(impl_->file + where + ": key '" + key_path(key) + "': " + message);
}

bool ConfigNode::has(const std::string& key) const {
  const YAML::Node& n = yaml(node_);
  return n.IsMap() && n[key] && !n[key].IsNull();
}

template <typename T>
std::optional<T> ConfigNode::get_optional(const std::string& key) const {
  const YAML::Node& n = yaml(node_);
  if (!n.IsMap()) throw ConfigError(impl_->file + position(n) + ": '" + path_ + "' must be a map");
  impl_->read_keys.insert(key_path(key));
  const YAML::Node v = n[key];
  if (!v || v.IsNull()) return std::nullopt;
  T out{};
  if (!convert(v, out)) fail(key, std::string("expected ") + type_name<T>() + ", got " + show(v));
  return out;
}

template <typename T>
T ConfigNode::get(const std::string& key) const {
  auto v = get_optional<T>(key);
  if (!v) fail(key, std::string("missing required key (") + type_name<T>() + ")");
  return *v;
}

template <typename T>
T ConfigNode::get(const std::string& key, const T& fallback) const {
  auto v = get_optional<T>(key);
  return v ? *v : fallback;
}

template <typename T>
T ConfigNode::get_in(const std::string& key, T lo, T hi) const {
  const T v = get<T>(key);
  if (is_nan(v) || !(v >= lo && v <= hi)) {
    std::ostringstream s;
    s << "value " << v << " is out of range [" << lo << ", " << hi << "]";
    fail(key, s.str());
  }
  return v;
}

template <typename T>
T ConfigNode::get_in(const std::string& key, T lo, T hi, T fallback) const {
  return has(key) ? get_in<T>(key, lo, hi) : get<T>(key, fallback);
}

std::string ConfigNode::get_choice(const std::string& key, const std::vector<std::string>& choices,
                                   const std::optional<std::string>& fallback) const {
  auto v = get_optional<std::string>(key);
  if (!v) {
    if (fallback) return *fallback;
    fail(key, "missing required key (a string)");
  }
  for (const auto& c : choices) {
    if (*v == c) return *v;
  }
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
  fail(key, "value '" + *v + "' is not one of: " + list);
}

Eigen::Isometry3d ConfigNode::get_pose(const std::string& key) const {
  const ConfigNode pose = child(key);
  auto vector3 = [&](const char* name, const char* what) {
    const auto v = pose.get<std::vector<double>>(name);
    if (v.size() != 3 || is_nan(v)) pose.fail(name, std::string("expected 3 finite numbers ") + what);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  };
  const int forms = (pose.has("quat_wxyz") ? 1 : 0) + (pose.has("rpy") ? 1 : 0) + (pose.has("target") ? 1 : 0);
  if (forms != 1) {
    fail(key,
         "give xyz with exactly one of quat_wxyz: [w, x, y, z], rpy: [roll, pitch, yaw] or "
         "(for cameras) eye: [x, y, z] with target: [x, y, z]");
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  try {
    if (pose.has("target")) {
      X = look_at(vector3("eye", "[x, y, z] in metres"), vector3("target", "[x, y, z] in metres"));
    } else {
      const Eigen::Vector3d p = vector3("xyz", "[x, y, z] in metres");
      Eigen::Quaterniond q;
      if (pose.has("quat_wxyz")) {
        const auto w = pose.get<std::vector<double>>("quat_wxyz");
        if (w.size() != 4) pose.fail("quat_wxyz", "expected 4 numbers [w, x, y, z]");
        q = Eigen::Quaterniond(w[0], w[1], w[2], w[3]);
      } else {
        const Eigen::Vector3d r = vector3("rpy", "[roll, pitch, yaw] in rad");
        q = Eigen::AngleAxisd(r[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(r[1], Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(r[0], Eigen::Vector3d::UnitX());
      }
      X = make_pose(p, q, "pose");
    }
  } catch (const InvalidArgument& e) {
    fail(key, e.what());
  }
  pose.finish();
  return X;
}

ConfigNode ConfigNode::child(const std::string& key) const {
  const YAML::Node& n = yaml(node_);
  impl_->read_keys.insert(key_path(key));
  const YAML::Node v = n.IsMap() ? n[key] : YAML::Node();
  if (!v) fail(key, "missing required section");
  if (!v.IsMap() && !v.IsSequence()) fail(key, "expected a map or a list, got " + show(v));
  return ConfigNode(impl_, hold(v), key_path(key));
}

std::vector<ConfigNode> ConfigNode::elements() const {
  const YAML::Node& n = yaml(node_);
  if (!n.IsSequence()) throw ConfigError(impl_->file + position(n) + ": key '" + path_ + "': expected a list");
  std::vector<ConfigNode> out;
  for (size_t i = 0; i < n.size(); ++i) {
    out.push_back(ConfigNode(impl_, hold(n[i]), path_ + "[" + std::to_string(i) + "]"));
  }
  return out;
}

std::vector<std::string> ConfigNode::keys() const {
  std::vector<std::string> out;
  const YAML::Node& n = yaml(node_);
  if (n.IsMap()) {
    for (const auto& kv : n) out.push_back(kv.first.as<std::string>());
  }
  return out;
}

void ConfigNode::finish() const {
  const YAML::Node& n = yaml(node_);
  if (!n.IsMap()) return;
  for (const auto& kv : n) {
    const std::string key = kv.first.as<std::string>();
    if (!impl_->read_keys.count(key_path(key))) {
      throw ConfigError(impl_->file + position(kv.first) + ": unknown key '" + key_path(key) + "' (value " +
                        show(kv.second) + ")");
    }
  }
}

#define CAVLA_CONFIG_INSTANTIATE(T)                                  \
  template T ConfigNode::get<T>(const std::string&) const;           \
  template T ConfigNode::get<T>(const std::string&, const T&) const; \
  template std::optional<T> ConfigNode::get_optional<T>(const std::string&) const;
CAVLA_CONFIG_INSTANTIATE(double)
CAVLA_CONFIG_INSTANTIATE(int)
CAVLA_CONFIG_INSTANTIATE(bool)
CAVLA_CONFIG_INSTANTIATE(std::string)
CAVLA_CONFIG_INSTANTIATE(std::vector<double>)
CAVLA_CONFIG_INSTANTIATE(std::vector<int>)
CAVLA_CONFIG_INSTANTIATE(std::vector<std::string>)
#undef CAVLA_CONFIG_INSTANTIATE
template double ConfigNode::get_in<double>(const std::string&, double, double) const;
template double ConfigNode::get_in<double>(const std::string&, double, double, double) const;
template int ConfigNode::get_in<int>(const std::string&, int, int) const;
template int ConfigNode::get_in<int>(const std::string&, int, int, int) const;

CameraModel camera_from_config(const ConfigNode& node) {
  constexpr double kBig = 1e9;
  CameraModel c;
  c.name = node.get<std::string>("name");
  c.width = node.get_in<int>("width", 1, 100000);
  c.height = node.get_in<int>("height", 1, 100000);
  if (node.has("fovy_deg")) {
    if (node.has("fx") || node.has("fy")) node.fail("fovy_deg", "give either fovy_deg or fx/fy/cx/cy, not both");
    const double fovy = node.get_in<double>("fovy_deg", 1e-6, 179.999);
    const CameraModel f = CameraModel::from_fovy(c.name, c.width, c.height, fovy);
    c.fx = f.fx;
    c.fy = f.fy;
    c.cx = f.cx;
    c.cy = f.cy;
  } else {
    c.fx = node.get_in<double>("fx", 1e-9, kBig);
    c.fy = node.get_in<double>("fy", 1e-9, kBig);
    c.cx = node.get_in<double>("cx", -kBig, kBig);
    c.cy = node.get_in<double>("cy", -kBig, kBig);
  }
  if (node.has("X_EC")) {
    if (node.has("X_BC"))
      node.fail("X_EC", "a camera is mounted either on the base (X_BC) or on the end effector (X_EC)");
    c.X_EC = node.get_pose("X_EC");
  } else {
    c.X_BC = node.get_pose("X_BC");
  }
  c.depth_min_m = node.get_in<double>("depth_min_m", 0.0, kBig, c.depth_min_m);
  c.depth_max_m = node.get_in<double>("depth_max_m", 0.0, kBig, c.depth_max_m);
  if (!(c.depth_max_m > c.depth_min_m)) node.fail("depth_max_m", "must be greater than depth_min_m");
  node.finish();
  c.validate();
  return c;
}

std::vector<CameraModel> load_cameras(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  std::vector<CameraModel> cameras;
  std::set<std::string> names;
  for (const ConfigNode& node : root.child("cameras").elements()) {
    cameras.push_back(camera_from_config(node));
    if (!names.insert(cameras.back().name).second)
      node.fail("name", "camera '" + cameras.back().name + "' is defined twice");
  }
  root.finish();
  return cameras;
}

}  // namespace cavla
