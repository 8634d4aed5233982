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

/// How ViewHold tells what hides a still object from the object having moved.
struct ViewHoldOptions {
  float in_front_m = 0.02f;  ///< a pixel this much nearer than the held view has something in front of it, m
  /// The view is held when more than this share of its pixels has something in front. Any, by
  /// default: a view taken again while a little of it is hidden loses that part, and an arm that
  /// comes down slowly in front would wear it down frame by frame.
  double hidden_share = 0.0;
  /// The object has left where it stood from this share of the view's pixels farther away than
  /// the view by in_front_m, or without depth.
  double moved_share = 0.25;
};

/// The last clear view of an object that does not move by itself: its mask and the depth under
/// it, from the last frame with nothing in front of it. While something passes in front (the arm
/// carrying a compound's second object past the first), the tracker's mask shrinks to what is
/// still seen, an object's top read from it slides down, and the track may be lost; the held
/// view stands in until nothing is in front again, or until the object has gone from where it
/// stood.
///
/// @code
///   cavla::ViewHold hold;
///   const Detection* d = ...;  // the object in this frame's detections, or nullptr
///   if (hold.update(d ? &d->mask : nullptr, frame.depth) == cavla::ViewHold::State::kHeld) {
///     // read the object from hold.mask() and hold.depth_m()
///   }
/// @endcode
class ViewHold {
 public:
  enum class State {
    kSeen,  ///< this frame's mask, which is now the held view
    kHeld,  ///< the held view stands in: something is in front of part of it, or the frame still
            ///< shows it where it was not found
    kGone,  ///< no view: not found and nothing held, or it has left where it stood
  };
  explicit ViewHold(ViewHoldOptions options = {});
  /// One frame: `mask` is the object's mask in it (nullptr or all zero: not found), `depth_m`
  /// the frame's depth. Throws RoiError when the two, or they and the held view, differ in size.
  State update(const Mask* mask, const Image<float>& depth_m);
  /// The view after update(): this frame's (kSeen), the held one (kHeld), or empty (kGone).
  const Mask& mask() const { return mask_; }
  /// The depth of the view's pixels, m (its other pixels are 0).
  const Image<float>& depth_m() const { return depth_m_; }

 private:
  ViewHoldOptions options_;
  Mask mask_;
  Image<float> depth_m_;
};

/// ViewHold::State's string: "seen", "held" or "gone".
const char* to_string(ViewHold::State s);

}  // namespace cavla
