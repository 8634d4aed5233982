#pragma once
// Private to `cavla`: the task-aware ROI of one camera through an episode, as the deployed loop
// computes it: the entities detected in the first frame by the point-cloud detector, tracked
// after; the gripper from kinematics; their union as the patch grid's weights.

#include <cavla_common/task.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/entities.hpp>
#include <cavla_roi/masks.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cavla::cli {

/// The scene instances an instruction's entities name, objects first (a region such as
/// "basket_1_contain_region" stands for its instance).
std::vector<std::string> entity_instances(const Entities& e, const TaskSpec& task);

/// The scene instance one entity names (entity_instances' element for it).
std::string entity_instance(const Entity& x, const TaskSpec& task);

/// How entity_positions_B reads a position from a mask (ModelOptions::entity_position).
enum class EntityPosition {
  kTopCentre,  ///< "top_centre": an object's top face's centre, a place's free spot
  kMean,       ///< "mean": the mean of the mask's points, as older checkpoints were trained
};
/// ModelOptions::entity_position's string; throws InvalidArgument naming the choices.
EntityPosition entity_position_from(const std::string& name);

/// Each of `names`' position in the base frame, in that order; none for a name not detected
/// or without depth: the policy's ROI entities (TaskContext::entity_positions_B). With
/// kTopCentre an object's is its top face's centre (mask_top_centre_B), and one of `places`
/// is where there is room on it (free_place_B), away from the detected ones of `occupants`;
/// without occupants, that is its centre too. With kMean every one is its mask's mean
/// (mask_centroid_B).
std::vector<std::optional<Eigen::Vector3f>> entity_positions_B(const Detections& d,
                                                               const std::vector<std::string>& names,
                                                               const Image<float>& depth, const CameraModel& camera,
                                                               EntityPosition how = EntityPosition::kTopCentre,
                                                               const std::vector<std::string>& places = {},
                                                               const std::vector<std::string>& occupants = {});

/// What a frame shows once each of `names` that something in front hides is read from its last
/// clear view (ViewHold): the arm passing in front of a compound's placed object, or, with
/// ModelOptions::hold_hidden_entities, the hand coming down over the object it grasps.
struct HeldViews {
  /// The frame's detections; each held one's mask is its held view, less the pixels where
  /// another detection not held (the object carried in front) is now seen.
  Detections scene;
  /// The frame's depth, m, with each held view's depth where it is hidden; none when none is held.
  std::optional<Image<float>> depth_m;
  std::vector<std::string> held;  ///< of `names`, those read from their held view
};
/// One frame through the views `holds` keeps of `names` (one per name; those of other names are
/// dropped, so a name that comes back starts afresh).
HeldViews hold_views(const Detections& d, const Image<float>& depth_m, const std::vector<std::string>& names,
                     std::map<std::string, ViewHold>& holds);

/// The names that hold_views keeps a view of: the objects outside a compound's focus (which
/// stand still while the arm works beside them), and with `every_object` every one of
/// `names` that is not a place.
std::vector<std::string> held_names(const std::vector<std::string>& names, const std::vector<std::string>& places,
                                    const std::vector<std::string>& occupants, bool every_object);

class TaskRoi {
 public:
  TaskRoi(const AppearanceCatalog& catalog, const RobotModel& robot, std::vector<std::string> names,
          std::map<std::string, std::string> types, RoiOptions options);
  /// One frame: the detections (found by detection the first time, by tracking after) and the ROI.
  /// `q`, when known, cuts the arm from the cloud and adds the gripper's mask.
  struct Step {
    Detections detections;
    RoiMask roi;
    std::vector<std::optional<Eigen::Vector3f>> entity_positions_B;  ///< of names(), in order
    /// With a focus (set_focus): the ROI of the focused entities and the gripper alone; `roi`
    /// keeps every entity (what is not an obstacle).
    std::optional<RoiMask> focus_roi;
    /// With a focus: the pixels of the objects outside it (a compound's object already placed,
    /// or still to be), undilated; none when there are none. The whole arm, the hand included,
    /// keeps clear of them (set_aside_map in learned_policy.cpp). An object that something in
    /// front hides (the arm, as it works beside it) is its last clear view (ViewHold).
    std::optional<Mask> aside;
    /// When a view is held (of an object outside the focus, or of any with set_hold_hidden):
    /// the depth to read `aside` and the positions from, m, the frame's with each held view's
    /// depth where something in front now hides it; none: the frame's own.
    std::optional<Image<float>> aside_depth_m;
    /// The objects read from their held view in this frame.
    std::vector<std::string> held;
    double track_ms = 0.0;  ///< the detection (first frame) or tracking update alone
  };
  Step step(const RgbdFrame& frame, const CameraModel& camera, const std::optional<Eigen::VectorXd>& q);
  const std::vector<std::string>& names() const { return names_; }
  /// Whether a step found the entities: the steps from the next on track them.
  bool detected() const { return started_; }
  /// Narrows Step::focus_roi to these of names() (a compound's current motion); empty: no focus.
  /// With a focus, the objects outside it occupy the places (entity_positions_B): the next
  /// object goes beside the one already placed.
  void set_focus(std::vector<std::string> names) { focus_ = std::move(names); }
  /// Which of names() are places (the instruction's locations), not objects.
  void set_places(std::vector<std::string> names) { places_ = std::move(names); }
  /// How positions are read (the checkpoint's ModelOptions::entity_position).
  void set_entity_position(EntityPosition how) { entity_position_ = how; }
  /// Whether every object, not only those outside the focus, is read from its last clear view
  /// while something in front hides it (the checkpoint's ModelOptions::hold_hidden_entities).
  void set_hold_hidden(bool every_object) { hold_every_object_ = every_object; }

 private:
  const AppearanceCatalog& catalog_;
  const RobotModel& robot_;
  std::vector<std::string> names_;
  std::vector<std::string> focus_;
  std::vector<std::string> places_;
  EntityPosition entity_position_ = EntityPosition::kTopCentre;
  bool hold_every_object_ = false;
  std::map<std::string, std::string> types_;
  RoiOptions options_;
  EntityTracker tracker_;
  std::map<std::string, ViewHold> holds_;  ///< of held_names()
  bool started_ = false;
};

}  // namespace cavla::cli
