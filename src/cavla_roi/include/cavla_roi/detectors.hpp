#pragma once
/// @file detectors.hpp
/// Where the entities are in an image, behind one interface: the simulator's segmentation
/// (ground truth for tests and training masks), external mask files (the hook for a detector
/// service such as Molmo or SAM 2 running elsewhere), and the gripper from forward kinematics.
///
/// @code
///   cavla::SegmentationDetector detector(simulation.segment_names());
///   const cavla::Detections d = detector.detect(frame, camera, {"ketchup_1", "basket_1"});
/// @endcode

#include <cavla_common/types.hpp>
#include <memory>
#include <string>
#include <vector>

#include "cavla_roi/entities.hpp"
#include "cavla_roi/masks.hpp"

namespace cavla {

class RobotModel;

struct Detection {
  std::string instance;
  Mask mask;
  std::size_t pixels = 0;
};

struct Detections {
  std::vector<Detection> found;
  std::vector<std::string> missing;   ///< asked for but not seen in this frame
  std::vector<std::string> warnings;  ///< e.g. why nothing could be detected
};

class Detector {
 public:
  virtual ~Detector() = default;
  /// Masks of `instances` in `frame` (taken by `camera`). Throws RoiError on bad input.
  virtual Detections detect(const RgbdFrame& frame, const CameraModel& camera,
                            const std::vector<std::string>& instances) = 0;
  virtual const char* name() const = 0;
};

/// Masks from the frame's segmentation (ids index `segment_names`, the simulator's body names).
class SegmentationDetector : public Detector {
 public:
  explicit SegmentationDetector(std::vector<std::string> segment_names);
  Detections detect(const RgbdFrame& frame, const CameraModel& camera,
                    const std::vector<std::string>& instances) override;
  const char* name() const override { return "segmentation"; }

 private:
  std::vector<std::string> names_;
};

/// Masks from PNG files, one per entity and frame: `pattern` with {camera}, {instance} and
/// {frame} (the frame index, zero-padded to 6 digits), e.g. "masks/{camera}/{instance}/{frame}.png".
/// A pixel above 127 is inside. A missing file means the entity is not seen.
class MaskFileDetector : public Detector {
 public:
  explicit MaskFileDetector(std::string pattern);
  void set_frame(int index) { frame_ = index; }
  Detections detect(const RgbdFrame& frame, const CameraModel& camera,
                    const std::vector<std::string>& instances) override;
  const char* name() const override { return "mask_files"; }
  std::string path_of(const std::string& camera, const std::string& instance) const;

 private:
  std::string pattern_;
  int frame_ = 0;
};

/// The gripper's collision capsules (the hand and fingers by default) at configuration q,
/// projected into `camera` with its X_BC: from forward kinematics, not segmentation, so it works
/// on a real robot. Throws RoiError on an unknown link.
Mask gripper_mask(const RobotModel& robot, const Eigen::VectorXd& q, const CameraModel& camera,
                  const std::vector<std::string>& links = {"panda_hand", "panda_leftfinger", "panda_rightfinger"});

}  // namespace cavla
