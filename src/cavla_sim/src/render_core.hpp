#pragma once
/// @file render_core.hpp
/// Private: offscreen RGB-D + segmentation rendering of a MuJoCo model and data that someone
/// else owns (the public Renderer, or a Simulation).

#include <mujoco/mujoco.h>

#include <cavla_common/types.hpp>
#include <memory>
#include <string>
#include <vector>

namespace cavla::detail {

struct GlContext;

/// Turns MuJoCo's errors into SimError (its default handler waits for Enter on stdin).
void install_mujoco_error_handler();
/// Compiles an MJCF string. Throws SimError with MuJoCo's message.
mjModel* compile_mjcf(const std::string& mjcf);

class RenderCore {
 public:
  RenderCore(const mjModel* model, mjData* data, int max_width, int max_height);
  ~RenderCore();
  RenderCore(const RenderCore&) = delete;
  RenderCore& operator=(const RenderCore&) = delete;

  const std::string& backend() const;
  RgbdFrame render(const std::string& name, int width, int height);
  const std::vector<std::string>& segment_names() const { return segment_names_; }

 private:
  const mjModel* model_;
  mjData* data_;
  std::unique_ptr<GlContext> gl_;
  mjvScene scene_;
  mjvOption option_;
  mjrContext context_;
  std::vector<std::string> segment_names_;
  int max_width_, max_height_;
};

/// The id of camera `name`; throws SimError listing the known cameras.
int camera_id(const mjModel* model, const std::string& name);
/// The CameraModel of a camera from its fovy, the resolution and its current pose.
CameraModel camera_model(const mjModel* model, const mjData* data, const std::string& name, int width, int height);

}  // namespace cavla::detail
