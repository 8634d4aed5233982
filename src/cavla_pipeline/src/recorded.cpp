#include "recorded.hpp"

#include <cavla_common/errors.hpp>

namespace cavla::cli {

namespace {

/// Copies image `step` of a (T, H, W[, C]) stack.
template <class T>
Image<T> slice(const NdArray<T>& stack, int step) {
  const int h = static_cast<int>(stack.shape.at(1)), w = static_cast<int>(stack.shape.at(2));
  const int c = stack.shape.size() > 3 ? static_cast<int>(stack.shape[3]) : 1;
  Image<T> out(w, h, c);
  const auto begin = stack.data.begin() + static_cast<long>(step) * w * h * c;
  std::copy(begin, begin + static_cast<long>(w) * h * c, out.data.begin());
  return out;
}

}  // namespace

Recorded Recorded::read(const std::string& path, int demo) {
  EpisodeReader reader(path);
  if (demo < 0 || static_cast<std::size_t>(demo) >= reader.num_demos()) {
    throw InvalidArgument(path + ": --demo " + std::to_string(demo) + " is out of range (" +
                          std::to_string(reader.num_demos()) + " demos)");
  }
  return Recorded{path, reader.info(), reader.read(static_cast<std::size_t>(demo))};
}

CameraModel Recorded::camera_at(const std::string& name, int step) const {
  const CameraModel* camera = nullptr;
  std::string names;
  for (const auto& c : info.cameras) {
    if (c.name == name) camera = &c;
    names += (names.empty() ? "" : ", ") + c.name;
  }
  if (camera == nullptr) {
    throw InvalidArgument(path + ": unknown camera '" + name + "' (the file has: " + (names.empty() ? "none" : names) +
                          ")");
  }
  if (step < 0 || step >= episode.length()) {
    throw InvalidArgument(path + ": step " + std::to_string(step) + " is out of range (" +
                          std::to_string(episode.length()) + " steps)");
  }
  CameraModel cam = *camera;
  if (cam.X_EC) {
    const Eigen::RowVectorXd w = episode.waypoints.row(step);
    Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
    X_BE.linear() = Eigen::Quaterniond(w(3), w(4), w(5), w(6)).normalized().toRotationMatrix();
    X_BE.translation() = w.head<3>().transpose();
    cam.X_BC = X_BE * *cam.X_EC;
  }
  return cam;
}

RgbdFrame Recorded::frame(const std::string& camera, int step) const {
  camera_at(camera, step);  // the camera and step checks
  if (!episode.depth.count(camera)) throw InvalidArgument(path + ": no depth of camera '" + camera + "'");
  RgbdFrame f;
  f.camera = camera;
  f.depth = slice(episode.depth.at(camera), step);
  if (episode.rgb.count(camera)) f.rgb = slice(episode.rgb.at(camera), step);
  if (episode.segmentation.count(camera)) f.segmentation = slice(episode.segmentation.at(camera), step);
  return f;
}

}  // namespace cavla::cli
