#include "cavla_common/rotation.hpp"

#include <cmath>
#include <sstream>

#include "cavla_common/errors.hpp"

namespace cavla {

Eigen::Quaterniond canonical(const Eigen::Quaterniond& q) {
  return q.w() < 0.0 ? Eigen::Quaterniond(-q.w(), -q.x(), -q.y(), -q.z()) : q;
}

Eigen::Quaterniond checked_unit_quaternion(const Eigen::Quaterniond& q, const std::string& what) {
  if (!q.coeffs().allFinite()) {
    std::ostringstream s;
    s << what << ": quaternion has a non-finite component (w=" << q.w() << ", x=" << q.x() << ", y=" << q.y()
      << ", z=" << q.z() << ")";
    throw InvalidArgument(s.str());
  }
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
    std::ostringstream s;
    s << what << ": quaternion norm " << norm << " differs from 1 by more than " << kQuaternionNormTolerance
      << " (w=" << q.w() << ", x=" << q.x() << ", y=" << q.y() << ", z=" << q.z() << ")";
    throw InvalidArgument(s.str());
  }
  return canonical(q.normalized());
}

Eigen::Quaterniond quaternion_from_rotation_vector(const Eigen::Vector3d& rotvec_rad) {
  const double angle = rotvec_rad.norm();
  if (angle < 1e-12) {
    // First-order expansion avoids dividing by a vanishing angle.
    Eigen::Quaterniond q(1.0, 0.5 * rotvec_rad.x(), 0.5 * rotvec_rad.y(), 0.5 * rotvec_rad.z());
    return q.normalized();
  }
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotvec_rad / angle));
}

Eigen::Vector3d rotation_vector_from_quaternion(const Eigen::Quaterniond& q_in) {
  const Eigen::Quaterniond q = canonical(q_in.normalized());
  const double s = q.vec().norm();
  if (s < 1e-12) return 2.0 * q.vec();  // small-angle limit of 2 * atan2(s, w) / s
  const double angle = 2.0 * std::atan2(s, q.w());
  return q.vec() * (angle / s);
}

Eigen::Isometry3d make_pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q, const std::string& what) {
  if (!p.allFinite()) {
    std::ostringstream s;
    s << what << ": position has a non-finite component (" << p.transpose() << ")";
    throw InvalidArgument(s.str());
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = checked_unit_quaternion(q, what).toRotationMatrix();
  X.translation() = p;
  return X;
}

Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d forward = target - eye;
  if (!forward.allFinite() || forward.norm() < 1e-9) {
    throw InvalidArgument("look_at: eye and target must be distinct finite points");
  }
  const Eigen::Vector3d z = forward.normalized();
  const Eigen::Vector3d x_raw = z.cross(up);
  if (x_raw.norm() < 1e-9) throw InvalidArgument("look_at: view direction is parallel to 'up'");
  const Eigen::Vector3d x = x_raw.normalized();
  const Eigen::Vector3d y = z.cross(x);  // image down
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = z;
  X.translation() = eye;
  return X;
}

}  // namespace cavla
