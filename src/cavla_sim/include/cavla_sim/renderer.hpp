#pragma once
/// @file renderer.hpp
/// Headless RGB-D rendering of an MJCF scene with MuJoCo through EGL (surfaceless platform, then
/// device platform); no display or window. Depth is metric: MuJoCo's z-buffer
/// is linearized with the model's near and far planes. Segmentation ids map to body names.

#include <cavla_common/types.hpp>
#include <memory>
#include <string>
#include <vector>

namespace cavla {

class Renderer {
 public:
  /// Compiles `mjcf` (throws SimError with MuJoCo's message) and creates an offscreen context
  /// (throws SimError when EGL fails). Images are at most max_width x
  /// max_height.
  Renderer(const std::string& mjcf, int max_width = 640, int max_height = 480);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// "egl-surfaceless" or "egl-device".
  const std::string& backend() const;

  /// RGB, metric depth and segmentation of camera `name`. Throws SimError on an unknown
  /// camera (listing the known ones) or a size beyond the maximum.
  RgbdFrame render(const std::string& name, int width, int height);

  /// The CameraModel of a camera, derived from its fovy, the resolution and its pose.
  CameraModel camera_model(const std::string& name, int width, int height) const;

  /// Body names by segmentation id (ids index this list; -1 in images is background).
  const std::vector<std::string>& segment_names() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
