#pragma once
/// @file config.hpp
/// Validated YAML configs. A ConfigNode remembers the file and the key path it came from, and
/// which keys were read, so that every error names file, line, key path and value:
///
/// @code
///   auto root = cavla::ConfigNode::load_file("configs/cameras/tabletop.yaml");
///   for (const auto& cam : root.child("cameras").elements()) {
///     double fx = cam.get_in<double>("fx", 1e-9, 1e9);  // range-checked, NaN refused
///     cam.finish();                                     // unknown keys are errors
///   }
///   root.finish();
/// @endcode

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_common/types.hpp"

namespace cavla {

/// A map or sequence node of a YAML config. Cheap to copy; copies share the record of which
/// keys were read.
class ConfigNode {
 public:
  /// Loads a YAML file. Throws ConfigError when it cannot be read or parsed.
  static ConfigNode load_file(const std::string& path);
  /// Parses YAML text; `source` stands for the file name in errors.
  static ConfigNode parse(const std::string& text, const std::string& source = "<string>");

  /// Whether `key` is present (does not mark it read).
  bool has(const std::string& key) const;

  /// Required scalar or list. T is one of double, int, bool, std::string,
  /// std::vector<double>, std::vector<int>, std::vector<std::string>.
  template <typename T>
  T get(const std::string& key) const;
  /// Optional scalar or list, with a fallback when absent.
  template <typename T>
  T get(const std::string& key, const T& fallback) const;
  /// Optional scalar or list, empty when absent.
  template <typename T>
  std::optional<T> get_optional(const std::string& key) const;
  /// Required number in the closed range [lo, hi]; NaN is always out of range.
  template <typename T>
  T get_in(const std::string& key, T lo, T hi) const;
  /// Optional number in [lo, hi] with a fallback.
  template <typename T>
  T get_in(const std::string& key, T lo, T hi, T fallback) const;
  /// A string that must be one of `choices`.
  std::string get_choice(const std::string& key, const std::vector<std::string>& choices,
                         const std::optional<std::string>& fallback = std::nullopt) const;
  /// A rigid pose written as `{xyz: [x, y, z], quat_wxyz: [w, x, y, z]}`,
  /// `{xyz: [...], rpy: [r, p, y]}` (rad, fixed-axis X then Y then Z), or, for cameras,
  /// `{eye: [x, y, z], target: [x, y, z]}` (OpenCV axes, see look_at).
  Eigen::Isometry3d get_pose(const std::string& key) const;

  /// A child map or sequence. Throws when absent or not a map/sequence.
  ConfigNode child(const std::string& key) const;
  /// The elements of a sequence node, each a ConfigNode with path `key[i]`.
  std::vector<ConfigNode> elements() const;
  /// Keys of a map node, in file order.
  std::vector<std::string> keys() const;

  /// Throws ConfigError naming the first key that was never read (an unknown key).
  void finish() const;

  const std::string& file() const;
  /// Dotted key path of this node, e.g. "cameras[1].intrinsics"; empty for the root.
  const std::string& path() const { return path_; }

  /// Raises a ConfigError for `key` of this node with the given message (for checks that a
  /// loader does itself, such as cross-field consistency).
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  struct Impl;
  ConfigNode(std::shared_ptr<Impl> impl, std::shared_ptr<void> node, std::string path);
  std::string key_path(const std::string& key) const;

  std::shared_ptr<Impl> impl_;  // file name and the set of keys read
  std::shared_ptr<void> node_;  // the YAML::Node (kept out of this header)
  std::string path_;
};

/// Reads a CameraModel from a map with keys name, width, height, fx, fy, cx, cy (or fovy_deg
/// instead of the four intrinsics), X_BC or X_EC, depth_min_m, depth_max_m.
CameraModel camera_from_config(const ConfigNode& node);

/// Reads `cameras:` (a sequence of camera maps) from a camera config file.
std::vector<CameraModel> load_cameras(const std::string& path);

}  // namespace cavla
