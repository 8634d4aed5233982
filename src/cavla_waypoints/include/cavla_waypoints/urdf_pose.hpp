#pragma once
/// @file urdf_pose.hpp
/// urdfdom's pose as an Eigen transform, for code that reads the robot's URDF itself (the
/// robot model here, the bench's MJCF writer). Needs urdfdom's headers.

#include <urdf_model/pose.h>

#include <Eigen/Geometry>

namespace cavla {

inline Eigen::Isometry3d to_eigen(const urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  X.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return X;
}

}  // namespace cavla
