#include "recorded.hpp"

#include <cavla_common/errors.hpp>

namespace cavla::cli {

Recorded Recorded::read(const std::string& path, int demo) {
  EpisodeReader reader(path);
  if (demo < 0 || static_cast<std::size_t>(demo) >= reader.num_demos()) {
    throw InvalidArgument(path + ": --demo " + std::to_string(demo) + " is out of range (" +
                          std::to_string(reader.num_demos()) + " demos)");
  }
  return Recorded{path, reader.info(), reader.read(static_cast<std::size_t>(demo))};
}

CameraModel Recorded::camera_at(const std::string& name, int step) const {
  try {
    return recorded_camera(info, episode, name, step);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(path + ": " + e.what());
  }
}

RgbdFrame Recorded::frame(const std::string& camera, int step) const {
  camera_at(camera, step);  // the camera and step checks, naming the file
  return recorded_frame(episode, camera, step);
}

}  // namespace cavla::cli
