#include "cavla_common/types.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "cavla_common/errors.hpp"
#include "cavla_common/rotation.hpp"

namespace cavla {
namespace {

constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void invalid(const std::string& what, double value, const std::string& expected) {
  std::ostringstream s;
  s << what << " = " << value << ": expected " << expected;
  throw InvalidArgument(s.str());
}

bool is_rigid(const Eigen::Isometry3d& X) {
  if (!X.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = X.linear();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() <= 1e-6 && R.determinant() >= 0.0;
}

void check_rigid(const Eigen::Isometry3d& X, const std::string& what) {
  if (is_rigid(X)) return;
  if (!X.matrix().allFinite()) throw InvalidArgument(what + ": pose has a non-finite entry");
  const Eigen::Matrix3d R = X.linear();
  invalid(what + " rotation orthogonality error", (R.transpose() * R - Eigen::Matrix3d::Identity()).norm(),
          "a proper rotation");
}

}  // namespace

void CameraModel::validate() const {
  const std::string who = "camera '" + name + "'";
  if (name.empty()) throw InvalidArgument("camera: name is empty");
  if (width <= 0) invalid(who + " width", width, "> 0 pixels");
  if (height <= 0) invalid(who + " height", height, "> 0 pixels");
  // !(x > 0) also catches NaN.
  if (!(fx > 0.0) || !std::isfinite(fx)) invalid(who + " fx", fx, "a finite value > 0");
  if (!(fy > 0.0) || !std::isfinite(fy)) invalid(who + " fy", fy, "a finite value > 0");
  if (!std::isfinite(cx)) invalid(who + " cx", cx, "a finite value");
  if (!std::isfinite(cy)) invalid(who + " cy", cy, "a finite value");
  if (!(depth_min_m >= 0.0) || !std::isfinite(depth_min_m)) {
    invalid(who + " depth_min_m", depth_min_m, "a finite value >= 0");
  }
  if (!(depth_max_m > depth_min_m) || !std::isfinite(depth_max_m)) {
    invalid(who + " depth_max_m", depth_max_m, "finite and > depth_min_m");
  }
  check_rigid(X_BC, who + " X_BC");
  if (X_EC) check_rigid(*X_EC, who + " X_EC");
}

CameraModel CameraModel::resized(int new_width, int new_height) const {
  if (new_width <= 0) invalid("camera '" + name + "' resized width", new_width, "> 0");
  if (new_height <= 0) invalid("camera '" + name + "' resized height", new_height, "> 0");
  CameraModel c = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  c.width = new_width;
  c.height = new_height;
  c.fx = fx * sx;
  c.fy = fy * sy;
  // Pixel centres sit at integer coordinates, so the principal point scales about -0.5.
  c.cx = (cx + 0.5) * sx - 0.5;
  c.cy = (cy + 0.5) * sy - 0.5;
  return c;
}

CameraModel CameraModel::cropped(int u0, int v0, int crop_width, int crop_height) const {
  const std::string who = "camera '" + name + "' crop";
  if (u0 < 0 || u0 >= width) invalid(who + " u0", u0, "in [0, width)");
  if (v0 < 0 || v0 >= height) invalid(who + " v0", v0, "in [0, height)");
  if (crop_width <= 0 || u0 + crop_width > width) invalid(who + " width", crop_width, "in (0, width - u0]");
  if (crop_height <= 0 || v0 + crop_height > height) {
    invalid(who + " height", crop_height, "in (0, height - v0]");
  }
  CameraModel c = *this;
  c.width = crop_width;
  c.height = crop_height;
  c.cx = cx - u0;
  c.cy = cy - v0;
  return c;
}

CameraModel CameraModel::from_fovy(const std::string& name, int width, int height, double fovy_deg) {
  if (!(fovy_deg > 0.0 && fovy_deg < 180.0)) invalid("camera '" + name + "' fovy_deg", fovy_deg, "in (0, 180)");
  CameraModel c;
  c.name = name;
  c.width = width;
  c.height = height;
  c.fy = 0.5 * height / std::tan(0.5 * fovy_deg * kPi / 180.0);
  c.fx = c.fy;
  c.cx = 0.5 * width - 0.5;
  c.cy = 0.5 * height - 0.5;
  return c;
}

double CameraModel::fovy_deg() const { return 2.0 * std::atan(0.5 * height / fy) * 180.0 / kPi; }

Waypoint Waypoint::from_row(const Eigen::Ref<const Eigen::VectorXd>& row, double time_from_start_s,
                            const std::string& what) {
  if (row.size() != 8) invalid(what + " size", static_cast<double>(row.size()), "8 (xyz, wxyz, gripper)");
  Waypoint w;
  w.time_from_start_s = time_from_start_s;
  w.X_BE = make_pose(row.head<3>(), Eigen::Quaterniond(row(3), row(4), row(5), row(6)), what);
  w.gripper = row(7);
  if (!(w.gripper >= 0.0 && w.gripper <= 1.0)) invalid(what + " gripper", w.gripper, "in [0, 1]");
  return w;
}

Eigen::Matrix<double, 8, 1> Waypoint::to_row() const {
  const Eigen::Quaterniond q = canonical(Eigen::Quaterniond(X_BE.linear()));
  Eigen::Matrix<double, 8, 1> r;
  r << X_BE.translation(), q.w(), q.x(), q.y(), q.z(), gripper;
  return r;
}

ActionChunk ActionChunk::from_rows(const Eigen::Ref<const Eigen::MatrixXd>& rows, double period_s) {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) invalid("action chunk period_s", period_s, "> 0");
  ActionChunk chunk;
  chunk.period_s = period_s;
  for (Eigen::Index k = 0; k < rows.rows(); ++k) {
    chunk.waypoints.push_back(
        Waypoint::from_row(rows.row(k).transpose(), period_s * (k + 1), "action chunk waypoint " + std::to_string(k)));
  }
  return chunk;
}

void ActionChunk::validate() const {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) invalid("action chunk period_s", period_s, "> 0");
  double previous = 0.0;
  for (size_t k = 0; k < waypoints.size(); ++k) {
    const Waypoint& w = waypoints[k];
    const std::string who = "action chunk waypoint " + std::to_string(k);
    if (!(w.time_from_start_s > previous)) {
      invalid(who + " time_from_start_s", w.time_from_start_s, "greater than the previous waypoint's");
    }
    previous = w.time_from_start_s;
    check_rigid(w.X_BE, who + " X_BE");
    if (!(w.gripper >= 0.0 && w.gripper <= 1.0)) invalid(who + " gripper", w.gripper, "in [0, 1]");
  }
}

std::vector<std::size_t> Trajectory::point_indices(int stride) const {
  if (stride < 1) invalid("trajectory stride", stride, ">= 1");
  std::vector<std::size_t> out;
  for (size_t i = 0; i < samples.size(); i += static_cast<size_t>(stride)) out.push_back(i);
  if (!samples.empty() && (samples.size() - 1) % static_cast<size_t>(stride) != 0) out.push_back(samples.size() - 1);
  return out;
}

Trajectory Trajectory::remainder(double elapsed_s) const {
  if (!std::isfinite(elapsed_s) || elapsed_s < 0.0)
    invalid("trajectory remainder elapsed_s", elapsed_s, "finite and >= 0");
  Trajectory out;
  out.sample_period_s = sample_period_s;
  out.joint_names = joint_names;
  if (samples.empty()) return out;
  // The last sample at or before elapsed_s: the controller's setpoint is there now.
  const auto after = std::upper_bound(samples.begin(), samples.end(), elapsed_s,
                                      [](double t, const TrajectorySample& s) { return t < s.t_s; });
  const auto first = after == samples.begin() ? after : std::prev(after);
  const double t0 = std::min(first->t_s, samples.back().t_s);
  for (auto it = first; it != samples.end(); ++it) {
    out.samples.push_back(*it);
    out.samples.back().t_s -= t0;
  }
  return out;
}

std::vector<JointTrajectoryPoint> Trajectory::to_joint_trajectory_points(int stride) const {
  std::vector<JointTrajectoryPoint> points;
  for (const std::size_t i : point_indices(stride)) {
    const TrajectorySample& s = samples[i];
    JointTrajectoryPoint p;
    p.positions.assign(s.q.data(), s.q.data() + s.q.size());
    p.velocities.assign(s.dq.data(), s.dq.data() + s.dq.size());
    p.accelerations.assign(s.ddq.data(), s.ddq.data() + s.ddq.size());
    p.time_from_start_s = s.t_s;
    points.push_back(std::move(p));
  }
  return points;
}

void Trajectory::validate() const {
  // Messages are built only on failure: this runs on every published trajectory.
  const auto n = static_cast<Eigen::Index>(joint_names.size());
  double previous = -1.0;
  for (size_t i = 0; i < samples.size(); ++i) {
    const TrajectorySample& s = samples[i];
    const auto who = [i] { return "trajectory sample " + std::to_string(i); };
    if (!std::isfinite(s.t_s) || !(s.t_s > previous)) invalid(who() + " t_s", s.t_s, "finite and increasing");
    previous = s.t_s;
    if (s.q.size() != n || s.dq.size() != n || s.ddq.size() != n) {
      invalid(who() + " q size", static_cast<double>(s.q.size()),
              std::to_string(n) + " (one per joint name), same for dq and ddq");
    }
    if (!s.q.allFinite() || !s.dq.allFinite() || !s.ddq.allFinite()) {
      throw InvalidArgument(who() + ": q, dq or ddq has a non-finite value");
    }
    if (!is_rigid(s.X_BE)) check_rigid(s.X_BE, who() + " X_BE");
    if (!s.V_BE.allFinite()) throw InvalidArgument(who() + ": V_BE has a non-finite value");
  }
}

}  // namespace cavla
