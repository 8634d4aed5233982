#pragma once
/// @file rotation.hpp
/// Rotation helpers shared by every package: the SO(3) exp/log maps and the quaternion
/// conventions of the design brief (normalized, w >= 0 when stored).

#include <Eigen/Geometry>
#include <string>

namespace cavla {

/// Quaternions whose norm is within this of 1 are normalized silently; others are refused.
/// 1e-3 covers float32 storage and text round trips, yet catches a wrong component order or
/// an unnormalized network output.
inline constexpr double kQuaternionNormTolerance = 1e-3;

/// Returns `q` with w >= 0 (q and -q are the same rotation).
Eigen::Quaterniond canonical(const Eigen::Quaterniond& q);

/// Validates and normalizes a quaternion read from outside (a file, a message, a network).
/// Throws InvalidArgument, naming `what`, when a component is not finite or when
/// |norm - 1| > kQuaternionNormTolerance. The result is unit and canonical.
Eigen::Quaterniond checked_unit_quaternion(const Eigen::Quaterniond& q, const std::string& what);

/// SO(3) exponential map: rotation vector (axis * angle, rad) to quaternion.
Eigen::Quaterniond quaternion_from_rotation_vector(const Eigen::Vector3d& rotvec_rad);

/// SO(3) logarithm: quaternion to rotation vector with angle in [0, pi].
Eigen::Vector3d rotation_vector_from_quaternion(const Eigen::Quaterniond& q);

/// Pose from a position and a wxyz quaternion (normalized and checked as above).
Eigen::Isometry3d make_pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q, const std::string& what);

/// Pose of a camera at `eye` looking at `target`, OpenCV axes (x right, y down, z forward),
/// with `up` (default +z of the parent frame) pointing up in the image. Throws
/// InvalidArgument when eye == target or the view direction is parallel to `up`.
Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

}  // namespace cavla
