#include "cavla_sim/renderer.hpp"

#include "render_core.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cavla_common/rotation.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "cavla_sim/errors.hpp"

namespace cavla {
namespace detail {
namespace {

constexpr EGLenum kPlatformSurfaceless = 0x31DD;  // EGL_PLATFORM_SURFACELESS_MESA
constexpr EGLenum kPlatformDevice = 0x313F;       // EGL_PLATFORM_DEVICE_EXT

}  // namespace

/// An OpenGL context with no window: EGL, surfaceless platform first, then the device platform.
/// (OSMesa is not offered: this MuJoCo build's GL loader cannot load from an OSMesa context.)
struct GlContext {
  std::string backend;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext egl = EGL_NO_CONTEXT;

  bool try_egl(EGLenum platform, void* native) {
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_display) return false;
    display = get_display(platform, native, nullptr);
    EGLint major = 0, minor = 0;
    if (display == EGL_NO_DISPLAY || !eglInitialize(display, &major, &minor)) return false;
    const EGLint attributes[] = {EGL_RED_SIZE,   8,  EGL_GREEN_SIZE,   8, EGL_BLUE_SIZE,       8,
                                 EGL_DEPTH_SIZE, 24, EGL_SURFACE_TYPE, 0, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                                 EGL_NONE};
    EGLConfig config;
    EGLint count = 0;
    if (!eglChooseConfig(display, attributes, &config, 1, &count) || count < 1) return false;
    if (!eglBindAPI(EGL_OPENGL_API)) return false;
    egl = eglCreateContext(display, config, EGL_NO_CONTEXT, nullptr);
    return egl != EGL_NO_CONTEXT && eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, egl);
  }

  bool try_egl_device() {
    auto query = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (!query) return false;
    EGLDeviceEXT devices[8];
    EGLint count = 0;
    if (!query(8, devices, &count)) return false;
    for (EGLint i = 0; i < count; ++i) {
      if (try_egl(kPlatformDevice, devices[i])) return true;
    }
    return false;
  }

  GlContext() {
    if (try_egl(kPlatformSurfaceless, EGL_DEFAULT_DISPLAY)) {
      backend = "egl-surfaceless";
    } else if (try_egl_device()) {
      backend = "egl-device";
    } else {
      throw SimError("no headless OpenGL: EGL failed on the surfaceless and the device platforms");
    }
  }

  void make_current() const {
    if (eglGetCurrentContext() != egl) eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, egl);
  }

  ~GlContext() {
    if (egl != EGL_NO_CONTEXT) {
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(display, egl);
    }
    // No eglTerminate: the display is shared by every context in the process, and terminating it
    // unloads Mesa's driver, whose teardown leaks a few bytes that LeakSanitizer then reports
    // against an unloaded (unsymbolizable) module.
  }
};

void install_mujoco_error_handler() {
  mju_user_error = [](const char* msg) { throw SimError(std::string("MuJoCo: ") + msg); };
}

mjModel* compile_mjcf(const std::string& mjcf) {
  install_mujoco_error_handler();
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  mj_makeEmptyFileVFS(&vfs, "scene.xml", static_cast<int>(mjcf.size()));
  std::memcpy(vfs.filedata[mj_findFileVFS(&vfs, "scene.xml")], mjcf.data(), mjcf.size());
  char error[1024] = "";
  mjModel* model = mj_loadXML("scene.xml", &vfs, error, sizeof error);
  mj_deleteVFS(&vfs);
  if (!model) throw SimError(std::string("MuJoCo rejected the scene: ") + error);
  return model;
}

int camera_id(const mjModel* model, const std::string& name) {
  const int id = mj_name2id(model, mjOBJ_CAMERA, name.c_str());
  if (id < 0) {
    std::string known;
    for (int i = 0; i < model->ncam; ++i)
      known += (known.empty() ? "" : ", ") + std::string(mj_id2name(model, mjOBJ_CAMERA, i));
    throw SimError("unknown camera '" + name + "' (the scene has: " + (known.empty() ? "none" : known) + ")");
  }
  return id;
}

CameraModel camera_model(const mjModel* model, const mjData* data, const std::string& name, int width, int height) {
  const int id = camera_id(model, name);
  CameraModel c = CameraModel::from_fovy(name, width, height, model->cam_fovy[id]);
  // MuJoCo's camera frame (x right, y up, looking along -z) to OpenCV's (y down, z forward).
  Eigen::Matrix3d R_mj;
  for (int i = 0; i < 9; ++i) R_mj(i / 3, i % 3) = data->cam_xmat[9 * id + i];
  c.X_BC.linear() = R_mj * Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  c.X_BC.translation() =
      Eigen::Vector3d(data->cam_xpos[3 * id], data->cam_xpos[3 * id + 1], data->cam_xpos[3 * id + 2]);
  return c;
}

RenderCore::RenderCore(const mjModel* model, mjData* data, int max_width, int max_height)
    : model_(model), data_(data), max_width_(max_width), max_height_(max_height) {
  if (model->vis.global.offwidth < max_width || model->vis.global.offheight < max_height) {
    throw SimError("the scene's offscreen buffer is smaller than " + std::to_string(max_width) + "x" +
                   std::to_string(max_height));
  }
  gl_ = std::make_unique<GlContext>();
  mjv_defaultScene(&scene_);
  mjv_defaultOption(&option_);
  mjr_defaultContext(&context_);
  mjv_makeScene(model_, &scene_, 2000);
  mjr_makeContext(model_, &context_, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &context_);
  for (int b = 0; b < model_->nbody; ++b) {
    const char* n = mj_id2name(model_, mjOBJ_BODY, b);
    segment_names_.push_back(n ? n : "body_" + std::to_string(b));
  }
}

RenderCore::~RenderCore() {
  gl_->make_current();
  mjr_freeContext(&context_);
  mjv_freeScene(&scene_);
}

const std::string& RenderCore::backend() const { return gl_->backend; }

RgbdFrame RenderCore::render(const std::string& name, int width, int height) {
  if (width < 1 || height < 1 || width > max_width_ || height > max_height_) {
    throw SimError("render size " + std::to_string(width) + "x" + std::to_string(height) + " is outside 1x1 .. " +
                   std::to_string(max_width_) + "x" + std::to_string(max_height_));
  }
  // Several contexts may live in one thread (a Renderer and a Simulation): make ours current.
  gl_->make_current();
  mjvCamera camera;
  mjv_defaultCamera(&camera);
  camera.type = mjCAMERA_FIXED;
  camera.fixedcamid = camera_id(model_, name);
  const mjrRect viewport = {0, 0, width, height};
  std::vector<unsigned char> rgb(static_cast<size_t>(width) * height * 3), ids(rgb.size());
  std::vector<float> z(static_cast<size_t>(width) * height);

  mjv_updateScene(model_, data_, &option_, nullptr, &camera, mjCAT_ALL, &scene_);
  scene_.flags[mjRND_SEGMENT] = 0;
  scene_.flags[mjRND_IDCOLOR] = 0;
  mjr_render(viewport, &scene_, &context_);
  mjr_readPixels(rgb.data(), z.data(), viewport, &context_);
  // Segmentation pass: every geom drawn in a flat colour that encodes its scene index + 1.
  scene_.flags[mjRND_SEGMENT] = 1;
  scene_.flags[mjRND_IDCOLOR] = 1;
  mjr_render(viewport, &scene_, &context_);
  mjr_readPixels(ids.data(), nullptr, viewport, &context_);
  scene_.flags[mjRND_SEGMENT] = 0;
  scene_.flags[mjRND_IDCOLOR] = 0;

  RgbdFrame frame;
  frame.stamp_s = data_->time;
  frame.camera = name;
  frame.rgb = Image<std::uint8_t>(width, height, 3);
  frame.depth = Image<float>(width, height, 1);
  frame.segmentation = Image<std::int32_t>(width, height, 1);
  const double extent = model_->stat.extent;
  const double near = model_->vis.map.znear * extent, far = model_->vis.map.zfar * extent;
  for (int v = 0; v < height; ++v) {
    const int row = height - 1 - v;  // OpenGL reads bottom-up
    for (int u = 0; u < width; ++u) {
      const size_t i = static_cast<size_t>(row) * width + u;
      for (int c = 0; c < 3; ++c) frame.rgb.at(v, u, c) = rgb[i * 3 + c];
      // Linearize the z-buffer: the distance along the optical axis, in metres.
      const double zb = z[i];
      frame.depth.at(v, u) = zb >= 1.0 ? 0.0f : static_cast<float>(near / (1.0 - zb * (1.0 - near / far)));
      const int segid = ids[i * 3] + ids[i * 3 + 1] * 256 + ids[i * 3 + 2] * 65536 - 1;
      int body = -1;
      if (segid >= 0 && segid < scene_.ngeom && scene_.geoms[segid].objtype == mjOBJ_GEOM) {
        body = model_->geom_bodyid[scene_.geoms[segid].objid];
      }
      frame.segmentation->at(v, u) = body;
    }
  }
  return frame;
}

}  // namespace detail

struct Renderer::Impl {
  mjModel* model = nullptr;
  mjData* data = nullptr;
  std::unique_ptr<detail::RenderCore> core;
  ~Impl() {
    core.reset();
    if (data) mj_deleteData(data);
    if (model) mj_deleteModel(model);
  }
};

Renderer::Renderer(const std::string& mjcf, int max_width, int max_height) : impl_(std::make_unique<Impl>()) {
  impl_->model = detail::compile_mjcf(mjcf);
  impl_->data = mj_makeData(impl_->model);
  mj_forward(impl_->model, impl_->data);
  impl_->core = std::make_unique<detail::RenderCore>(impl_->model, impl_->data, max_width, max_height);
}

Renderer::~Renderer() = default;
const std::string& Renderer::backend() const { return impl_->core->backend(); }
const std::vector<std::string>& Renderer::segment_names() const { return impl_->core->segment_names(); }
CameraModel Renderer::camera_model(const std::string& name, int width, int height) const {
  return detail::camera_model(impl_->model, impl_->data, name, width, height);
}
RgbdFrame Renderer::render(const std::string& name, int width, int height) {
  return impl_->core->render(name, width, height);
}

}  // namespace cavla
