#pragma once
// Private to `cavla`: frames of recorded episodes, for the verbs that look at one (depth cloud,
// roi show).

#include <cavla_common/episode.hpp>
#include <cavla_common/types.hpp>
#include <string>

namespace cavla::cli {

/// One demo of an episode file and the camera models it was recorded with.
struct Recorded {
  std::string path;
  EpisodeFileInfo info;
  Episode episode;

  /// Reads demo `demo`; throws InvalidArgument when it is out of range.
  static Recorded read(const std::string& path, int demo);
  /// The camera called `name`, its X_BC at `step` (a wrist camera follows the recorded TCP pose).
  /// Throws InvalidArgument naming the cameras the file has, or the step range.
  CameraModel camera_at(const std::string& name, int step) const;
  /// The RGB-D frame (and segmentation when recorded) of `camera` at `step`. Throws
  /// InvalidArgument when the file has no depth of that camera or the step is out of range.
  RgbdFrame frame(const std::string& camera, int step) const;
};

}  // namespace cavla::cli
