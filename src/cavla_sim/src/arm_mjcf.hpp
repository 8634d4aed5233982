#pragma once
/// @file arm_mjcf.hpp
/// Private: the arm of a URDF as an MJCF body tree (capsules from its collision cylinders,
/// inertials, joint limits), with finger pads for grasping and torque / position actuators.

#include <cavla_common/types.hpp>
#include <string>
#include <vector>

namespace cavla::detail {

struct ArmMjcf {
  std::string bodies;                      ///< <body> tree to place in <worldbody>
  std::string actuators;                   ///< <actuator> children
  std::string equality;                    ///< <equality> children (the finger coupling)
  std::vector<std::string> arm_joints;     ///< revolute joints on the chain, in order
  std::vector<std::string> finger_joints;  ///< prismatic finger joints
  std::vector<std::string> finger_pads;    ///< geoms that touch a grasped object
};

/// Converts the tree under `base_link`. Cameras with an `X_EC` are mounted in `tip_link`.
/// Throws SimError when the URDF cannot be read or has geometry other than cylinders and spheres.
ArmMjcf arm_mjcf(const std::string& urdf_path, const std::string& base_link, const std::string& tip_link,
                 const std::vector<CameraModel>& wrist_cameras);

/// MJCF number and vector formatting shared by the scene writer.
std::string num(double v);
std::string vec(const Eigen::Vector3d& v);
/// A camera element: MuJoCo cameras look along -z with y up; OpenCV's along +z with y down.
std::string camera_element(const CameraModel& c, const Eigen::Isometry3d& X_parent_C);

}  // namespace cavla::detail
