#pragma once
/// @file tracker.hpp
/// Masks that follow their objects from frame to frame, by re-detection with association: each
/// track keeps its object's 3-D box, velocity and colour; in the next frame only the points
/// near the predicted box are clustered (the arm cut out when its configuration is known), and
/// the clusters whose colour matches the track become its new mask; a point that two objects'
/// tracks both take (the two touch: one cluster) goes to one of them, by colour or else by the
/// nearer predicted box. Flat areas do not move, so
/// they are re-found by colour inside their first box. A lost track is kept (the arm may hide
/// an object for seconds) and looks further afield each frame. Any detector can start the tracks.
///
/// @code
///   cavla::EntityTracker tracker(catalog);
///   tracker.start(frame0, camera, detector.detect(frame0, camera, names));
///   for (...) {
///     tracker.set_robot(&robot, state.q);
///     const cavla::Detections d = tracker.update(frame, camera);   // masks in this frame
///   }
/// @endcode

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_roi/cloud_detector.hpp"

namespace cavla {

/// The scoring convention of the tracking tests and `cavla bench roi`: an entity that the
/// segmentation sees with less than this share of its first frame's pixels is mostly hidden (by
/// the arm, as a held object often is), and its IoU there is not scored; a sliver's IoU measures
/// its boundary pixels rather than the tracker.
inline constexpr double kMostlyHiddenShare = 0.15;

struct TrackerOptions {
  CloudDetectorOptions cloud;   ///< crop, plane, clustering and colour settings
  float gate_margin_m = 0.04f;  ///< search box around the predicted box
  /// While an object is lost its search box grows by gate_margin_m per frame, up to this.
  float max_gate_margin_m = 0.25f;
  double max_colour_distance = 0.6;  ///< a cluster further from the track's colour is another object
};

/// One followed entity.
struct Track {
  std::string instance;
  bool flat = false;
  Mask mask;  ///< in the last frame (empty while lost)
  Eigen::Vector3f min_B = Eigen::Vector3f::Zero(), max_B = Eigen::Vector3f::Zero();  ///< 3-D box, base frame, m
  Eigen::Vector3f velocity_B = Eigen::Vector3f::Zero();                              ///< m per frame
  Eigen::VectorXf histogram;  ///< chromaticity histogram of its points
  int lost_frames = 0;        ///< consecutive frames without a match
};

class EntityTracker {
 public:
  explicit EntityTracker(AppearanceCatalog catalog, TrackerOptions options = {});
  ~EntityTracker();

  /// Starts one track per found detection (any detector's masks), fitting the table plane of
  /// this frame once. Throws RoiError on a frame without depth or colour, or from another camera.
  /// Returns false, with the reason in warnings(), when the frame has no table plane.
  bool start(const RgbdFrame& frame, const CameraModel& camera, const Detections& initial);
  /// The arm at `q` is cut from the cloud; call before each update (empty to stop).
  void set_robot(const RobotModel* robot, std::optional<Eigen::VectorXd> q);
  /// Follows every track into `frame`: found = tracks seen in it, missing = tracks not seen.
  Detections update(const RgbdFrame& frame, const CameraModel& camera);

  const std::vector<Track>& tracks() const;
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
