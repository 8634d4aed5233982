#include "cavla_waypoints/robot_model.hpp"

#include <urdf_parser/urdf_parser.h>
#include <array>
#include <cavla_common/config.hpp>
#include <cavla_common/rotation.hpp>
#include <cmath>
#include <filesystem>
#include <kdl/chain.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <map>
#include <random>
#include <sstream>

#include "cavla_waypoints/errors.hpp"
#include "cavla_waypoints/urdf_pose.hpp"

namespace cavla {
namespace {

Eigen::Isometry3d to_eigen(const KDL::Frame& f) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = f.M(r, c);
    X.translation()(r) = f.p(r);
  }
  return X;
}

Eigen::VectorXd vector_of(const ConfigNode& node, const std::string& key, int n, double lo, double hi) {
  const auto v = node.get<std::vector<double>>(key);
  if (n >= 0 && static_cast<int>(v.size()) != n) {
    node.fail(key, "expected " + std::to_string(n) + " values (one per joint), got " + std::to_string(v.size()));
  }
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) {
    if (!(v[i] >= lo && v[i] <= hi)) {
      std::ostringstream s;
      s << "joint " << i + 1 << ": value " << v[i] << " is out of range [" << lo << ", " << hi << "]";
      node.fail(key, s.str());
    }
    out(static_cast<Eigen::Index>(i)) = v[i];
  }
  return out;
}

Eigen::Vector3d vector3_of(const ConfigNode& node, const std::string& key) {
  const Eigen::VectorXd v = vector_of(node, key, 3, -1e3, 1e3);
  return v;
}

}  // namespace

const char* to_string(IkStatus s) {
  switch (s) {
    case IkStatus::kSolved:
      return "solved";
    case IkStatus::kNotConverged:
      return "not_converged";
  }
  return "unknown";
}

void Limits::validate() const {
  const auto n = position_min_rad.size();
  auto check = [&](const Eigen::VectorXd& v, const char* name, bool positive) {
    if (v.size() != n) {
      throw WaypointsError(std::string("limits ") + name + ": " + std::to_string(v.size()) + " entries, expected " +
                           std::to_string(n));
    }
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v(i)) || (positive && !(v(i) > 0.0))) {
        std::ostringstream s;
        s << "limits " << name << " joint " << i + 1 << " = " << v(i) << ": expected " << (positive ? "> 0" : "finite");
        throw WaypointsError(s.str());
      }
    }
  };
  if (n == 0) throw WaypointsError("limits: no joints");
  check(position_min_rad, "position_min_rad", false);
  check(position_max_rad, "position_max_rad", false);
  check(velocity_rad_s, "velocity_rad_s", true);
  check(acceleration_rad_s2, "acceleration_rad_s2", true);
  check(jerk_rad_s3, "jerk_rad_s3", true);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(position_min_rad(i) < position_max_rad(i))) {
      std::ostringstream s;
      s << "limits joint " << i + 1 << ": position_min_rad " << position_min_rad(i) << " >= position_max_rad "
        << position_max_rad(i);
      throw WaypointsError(s.str());
    }
  }
  for (auto [v, name] : {std::pair{cartesian_speed_m_s, "cartesian_speed_m_s"},
                         std::pair{cartesian_acceleration_m_s2, "cartesian_acceleration_m_s2"},
                         std::pair{cartesian_jerk_m_s3, "cartesian_jerk_m_s3"}}) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      std::ostringstream s;
      s << "limits " << name << " = " << v << ": expected > 0";
      throw WaypointsError(s.str());
    }
  }
  if (!((workspace_max_m - workspace_min_m).array() > 0.0).all()) {
    throw WaypointsError("limits workspace: max_m must exceed min_m on every axis");
  }
}

Eigen::Vector3d rotation_error(const Eigen::Matrix3d& R_target, const Eigen::Matrix3d& R) {
  return rotation_vector_from_quaternion(Eigen::Quaterniond(R_target * R.transpose()));
}

struct RobotModel::Impl {
  std::string name;
  std::string urdf_path, base_link, tip_link;
  KDL::Chain chain;
  std::vector<std::string> joint_names;
  Limits limits;
  Eigen::VectorXd rest;
  double gripper_max_width_m = 0.08;
  std::vector<Capsule> capsules;
  // The chain frame each capsule moves with (0 = base, k = tip of segment k-1).
  std::vector<int> capsule_frame;
  std::vector<int> segment_joint;  // joint index of each segment, -1 for fixed

  // All chain frames: frames[0] = base, frames[k] = tip of segment k-1.
  void frames(const Eigen::VectorXd& q, std::vector<KDL::Frame>& out) const {
    out.resize(chain.getNrOfSegments() + 1);
    out[0] = KDL::Frame::Identity();
    for (unsigned k = 0; k < chain.getNrOfSegments(); ++k) {
      const int j = segment_joint[k];
      out[k + 1] = out[k] * chain.getSegment(k).pose(j >= 0 ? q(j) : 0.0);
    }
  }
};

RobotModel::RobotModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RobotModel::RobotModel(const RobotModel& o) : impl_(std::make_unique<Impl>(*o.impl_)) {}
RobotModel& RobotModel::operator=(const RobotModel& o) {
  impl_ = std::make_unique<Impl>(*o.impl_);
  return *this;
}
RobotModel::RobotModel(RobotModel&&) noexcept = default;
RobotModel& RobotModel::operator=(RobotModel&&) noexcept = default;
RobotModel::~RobotModel() = default;

RobotModel RobotModel::load(const std::string& yaml_path) {
  const ConfigNode root = ConfigNode::load_file(yaml_path);
  const ConfigNode robot = root.child("robot");
  auto impl = std::make_unique<Impl>();
  impl->name = robot.get<std::string>("name");
  const std::string urdf_rel = robot.get<std::string>("urdf");
  const std::string base = robot.get<std::string>("base_link");
  const std::string tip = robot.get<std::string>("tip_link");
  const std::filesystem::path urdf_path = std::filesystem::path(yaml_path).parent_path() / urdf_rel;
  impl->urdf_path = urdf_path.string();
  impl->base_link = base;
  impl->tip_link = tip;

  if (!std::filesystem::exists(urdf_path)) robot.fail("urdf", "file '" + urdf_path.string() + "' does not exist");
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDFFile(urdf_path.string());
  if (!model) throw WaypointsError(urdf_path.string() + ": not a valid URDF");
  KDL::Tree tree;
  if (!kdl_parser::treeFromUrdfModel(*model, tree))
    throw WaypointsError(urdf_path.string() + ": KDL cannot build a tree");
  if (!tree.getChain(base, tip, impl->chain)) {
    throw WaypointsError(urdf_path.string() + ": no chain from base_link '" + base + "' to tip_link '" + tip + "'");
  }
  std::map<std::string, int> frame_of_link{{base, 0}};
  for (unsigned k = 0; k < impl->chain.getNrOfSegments(); ++k) {
    const KDL::Segment& seg = impl->chain.getSegment(k);
    if (seg.getJoint().getType() != KDL::Joint::Fixed) {
      impl->segment_joint.push_back(static_cast<int>(impl->joint_names.size()));
      impl->joint_names.push_back(seg.getJoint().getName());
    } else {
      impl->segment_joint.push_back(-1);
    }
    frame_of_link[seg.getName()] = static_cast<int>(k + 1);
  }
  const int n = static_cast<int>(impl->joint_names.size());

  const ConfigNode lim = root.child("limits");
  Limits& L = impl->limits;
  L.position_min_rad = vector_of(lim, "position_min_rad", n, -1e3, 1e3);
  L.position_max_rad = vector_of(lim, "position_max_rad", n, -1e3, 1e3);
  L.velocity_rad_s = vector_of(lim, "velocity_rad_s", n, 1e-9, 1e6);
  L.acceleration_rad_s2 = vector_of(lim, "acceleration_rad_s2", n, 1e-9, 1e9);
  L.jerk_rad_s3 = vector_of(lim, "jerk_rad_s3", n, 1e-9, 1e12);
  L.cartesian_speed_m_s = lim.get_in<double>("cartesian_speed_m_s", 1e-9, 1e3);
  L.cartesian_acceleration_m_s2 = lim.get_in<double>("cartesian_acceleration_m_s2", 1e-9, 1e6);
  L.cartesian_jerk_m_s3 = lim.get_in<double>("cartesian_jerk_m_s3", 1e-9, 1e9);
  lim.finish();
  const ConfigNode ws = root.child("workspace");
  L.workspace_min_m = vector3_of(ws, "min_m");
  L.workspace_max_m = vector3_of(ws, "max_m");
  ws.finish();
  L.validate();

  impl->rest = vector_of(robot, "rest_posture_rad", n, -1e3, 1e3);
  impl->gripper_max_width_m = robot.get_in<double>("gripper_max_width_m", 0.0, 1.0, 0.08);
  robot.finish();
  root.finish();
  for (int i = 0; i < n; ++i) {
    if (impl->rest(i) < L.position_min_rad(i) || impl->rest(i) > L.position_max_rad(i)) {
      throw WaypointsError(yaml_path + ": rest_posture_rad joint " + std::to_string(i + 1) + " is outside its limits");
    }
  }

  // Frames after the last moving segment are the flange's: what hangs there is the end effector.
  int last_moving_frame = 0;
  for (unsigned k = 0; k < impl->chain.getNrOfSegments(); ++k) {
    if (impl->segment_joint[k] >= 0) last_moving_frame = static_cast<int>(k + 1);
  }
  // Capsules from the URDF's collision cylinders and spheres.
  for (const auto& [link_name, link] : model->links_) {
    int frame = -1;
    Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
    Eigen::Vector3d opening_L = Eigen::Vector3d::Zero();
    if (auto it = frame_of_link.find(link_name); it != frame_of_link.end()) {
      frame = it->second;
    } else if (link->parent_joint && frame_of_link.count(link->parent_joint->parent_link_name)) {
      // One joint off the chain (a finger): place it with prismatic joints fully open.
      const auto& joint = link->parent_joint;
      frame = frame_of_link.at(joint->parent_link_name);
      offset = to_eigen(joint->parent_to_joint_origin_transform);
      if (joint->type == urdf::Joint::PRISMATIC && joint->limits) {
        const Eigen::Vector3d travel_J =
            Eigen::Vector3d(joint->axis.x, joint->axis.y, joint->axis.z) * joint->limits->upper;
        opening_L = offset.linear() * travel_J;
        offset.translate(travel_J);
      }
    } else {
      continue;  // not attached to the arm's chain
    }
    for (const auto& collision : link->collision_array) {
      if (!collision || !collision->geometry) continue;
      const Eigen::Isometry3d X = offset * to_eigen(collision->origin);
      Capsule c;
      c.link = link_name;
      c.end_effector = frame > last_moving_frame;
      c.opening_L = opening_L;
      if (collision->geometry->type == urdf::Geometry::CYLINDER) {
        const auto* cyl = static_cast<const urdf::Cylinder*>(collision->geometry.get());
        c.a_L = X * Eigen::Vector3d(0, 0, -0.5 * cyl->length);
        c.b_L = X * Eigen::Vector3d(0, 0, 0.5 * cyl->length);
        c.radius_m = cyl->radius;
      } else if (collision->geometry->type == urdf::Geometry::SPHERE) {
        c.a_L = c.b_L = X.translation();
        c.radius_m = static_cast<const urdf::Sphere*>(collision->geometry.get())->radius;
      } else {
        throw WaypointsError(urdf_path.string() + ": link '" + link_name +
                             "': only cylinder (capsule) and sphere collisions are supported");
      }
      impl->capsules.push_back(c);
      impl->capsule_frame.push_back(frame);
    }
  }
  return RobotModel(std::move(impl));
}

const std::string& RobotModel::name() const { return impl_->name; }
const std::string& RobotModel::urdf_path() const { return impl_->urdf_path; }
const std::string& RobotModel::base_link() const { return impl_->base_link; }
const std::string& RobotModel::tip_link() const { return impl_->tip_link; }
int RobotModel::num_joints() const { return static_cast<int>(impl_->joint_names.size()); }
const std::vector<std::string>& RobotModel::joint_names() const { return impl_->joint_names; }
const Limits& RobotModel::limits() const { return impl_->limits; }
const Eigen::VectorXd& RobotModel::rest_posture() const { return impl_->rest; }
double RobotModel::gripper_max_width_m() const { return impl_->gripper_max_width_m; }
const std::vector<Capsule>& RobotModel::capsules() const { return impl_->capsules; }

Eigen::Isometry3d RobotModel::forward_kinematics(const Eigen::VectorXd& q) const {
  if (q.size() != num_joints())
    throw WaypointsError("forward_kinematics: q has " + std::to_string(q.size()) + " entries");
  KDL::Frame f = KDL::Frame::Identity();
  for (unsigned k = 0; k < impl_->chain.getNrOfSegments(); ++k) {
    const int j = impl_->segment_joint[k];
    f = f * impl_->chain.getSegment(k).pose(j >= 0 ? q(j) : 0.0);
  }
  return to_eigen(f);
}

void RobotModel::kinematics(const Eigen::VectorXd& q, Eigen::Isometry3d& X_BE,
                            Eigen::Matrix<double, 6, Eigen::Dynamic>& J) const {
  if (q.size() != num_joints()) throw WaypointsError("kinematics: q has " + std::to_string(q.size()) + " entries");
  // One pass: joint axes and origins in the base frame, then J_i = [z_i; z_i x (p_tip - p_i)].
  // A fixed-size stack buffer: this runs thousands of times per smoothing call.
  constexpr unsigned kMaxSegments = 32;
  const unsigned segments = impl_->chain.getNrOfSegments();
  if (segments + 1 > kMaxSegments) throw WaypointsError("kinematics: more than 31 segments in the chain");
  std::array<KDL::Frame, kMaxSegments> frames;
  frames[0] = KDL::Frame::Identity();
  for (unsigned k = 0; k < segments; ++k) {
    const int j = impl_->segment_joint[k];
    frames[k + 1] = frames[k] * impl_->chain.getSegment(k).pose(j >= 0 ? q(j) : 0.0);
  }
  X_BE = to_eigen(frames[segments]);
  J.setZero(6, num_joints());
  const Eigen::Vector3d p_tip = X_BE.translation();
  for (unsigned k = 0; k < impl_->chain.getNrOfSegments(); ++k) {
    const int j = impl_->segment_joint[k];
    if (j < 0) continue;
    const KDL::Joint& joint = impl_->chain.getSegment(k).getJoint();
    // The joint sits at the root of segment k, i.e. in frame k, with its own origin and axis.
    const KDL::Vector axis_kdl = frames[k].M * joint.JointAxis();
    const KDL::Vector origin_kdl = frames[k] * joint.JointOrigin();
    const Eigen::Vector3d z(axis_kdl.x(), axis_kdl.y(), axis_kdl.z());
    const Eigen::Vector3d p(origin_kdl.x(), origin_kdl.y(), origin_kdl.z());
    if (joint.getType() >= KDL::Joint::TransAxis) {
      J.block<3, 1>(3, j) = z;
    } else {
      J.block<3, 1>(0, j) = z;
      J.block<3, 1>(3, j) = z.cross(p_tip - p);
    }
  }
}

Eigen::Matrix<double, 6, Eigen::Dynamic> RobotModel::jacobian(const Eigen::VectorXd& q) const {
  Eigen::Isometry3d X;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J;
  kinematics(q, X, J);
  return J;
}

std::vector<PlacedCapsule> RobotModel::placed_capsules(const Eigen::VectorXd& q, double opening) const {
  if (q.size() != num_joints()) throw WaypointsError("placed_capsules: q has " + std::to_string(q.size()) + " entries");
  if (!(opening >= 0.0 && opening <= 1.0))
    throw WaypointsError("placed_capsules: opening = " + std::to_string(opening) + ": expected within [0, 1]");
  std::vector<KDL::Frame> frames;
  impl_->frames(q, frames);
  std::vector<PlacedCapsule> out;
  out.reserve(impl_->capsules.size());
  for (size_t i = 0; i < impl_->capsules.size(); ++i) {
    const Eigen::Isometry3d X = to_eigen(frames[static_cast<size_t>(impl_->capsule_frame[i])]);
    const Capsule& c = impl_->capsules[i];
    const Eigen::Vector3d closing_L = (1.0 - opening) * c.opening_L;
    out.push_back({X * (c.a_L - closing_L), X * (c.b_L - closing_L), c.radius_m});
  }
  return out;
}

bool RobotModel::within_position_limits(const Eigen::VectorXd& q, double tolerance_rad) const {
  const Limits& L = impl_->limits;
  return q.size() == num_joints() && ((q - L.position_min_rad).array() >= -tolerance_rad).all() &&
         ((L.position_max_rad - q).array() >= -tolerance_rad).all();
}

IkResult RobotModel::inverse_kinematics(const Eigen::Isometry3d& X_target, const Eigen::VectorXd& seed,
                                        const IkOptions& o) const {
  const int n = num_joints();
  if (!X_target.matrix().allFinite()) throw WaypointsError("inverse_kinematics: target pose has a non-finite entry");
  if (seed.size() != n || !seed.allFinite()) {
    throw WaypointsError("inverse_kinematics: seed must have " + std::to_string(n) + " finite entries");
  }
  const Limits& L = impl_->limits;
  std::mt19937_64 rng(o.seed);
  IkResult best;
  best.q = seed;
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Isometry3d X;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J;
  const Eigen::Matrix<double, 6, 6> damping = o.damping * o.damping * Eigen::Matrix<double, 6, 6>::Identity();
  for (int attempt = 0; attempt < 2 + o.restarts; ++attempt) {
    Eigen::VectorXd q;
    if (attempt == 0) {
      q = seed.cwiseMax(L.position_min_rad).cwiseMin(L.position_max_rad);
    } else if (attempt == 1) {
      q = impl_->rest;
    } else {
      q.resize(n);
      for (int i = 0; i < n; ++i) {
        std::uniform_real_distribution<double> u(L.position_min_rad(i), L.position_max_rad(i));
        q(i) = u(rng);
      }
    }
    for (int it = 0; it < o.max_iterations; ++it) {
      ++best.iterations;
      kinematics(q, X, J);
      Eigen::Matrix<double, 6, 1> e;
      e.head<3>() = rotation_error(X_target.linear(), X.linear());
      e.tail<3>() = X_target.translation() - X.translation();
      const double pe = e.tail<3>().norm(), re = e.head<3>().norm();
      const double cost = pe + 0.1 * re;
      if (cost < best_cost) {
        best_cost = cost;
        best.q = q;
        best.position_error_m = pe;
        best.rotation_error_rad = re;
      }
      if (pe < o.position_tolerance_m && re < o.rotation_tolerance_rad) {
        best.q = q;
        best.position_error_m = pe;
        best.rotation_error_rad = re;
        best.status = IkStatus::kSolved;
        return best;
      }
      // dq = J^T (J J^T + lambda^2 I)^-1 e + (I - J^+ J) k (q_rest - q)
      const Eigen::Matrix<double, 6, 6> A = J * J.transpose() + damping;
      const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(A);
      Eigen::VectorXd dq = J.transpose() * ldlt.solve(e);
      // The damped projection leaks a little of the pull into the task space, so the pull
      // fades out near the target; otherwise it would hold the error above tolerance.
      const double fade = std::min(1.0, cost / 0.01);
      const Eigen::VectorXd pull = o.nullspace_gain * fade * (impl_->rest - q);
      dq += pull - J.transpose() * ldlt.solve(J * pull);
      const double step = dq.cwiseAbs().maxCoeff();
      if (step > o.max_step_rad) dq *= o.max_step_rad / step;
      q = (q + dq).cwiseMax(L.position_min_rad).cwiseMin(L.position_max_rad);
    }
  }
  best.status = IkStatus::kNotConverged;
  return best;
}

std::vector<Eigen::VectorXd> chained_ik(const RobotModel& robot, const Eigen::VectorXd& q_start,
                                        const ActionChunk& chunk) {
  IkOptions ik;
  ik.restarts = 0;
  std::vector<Eigen::VectorXd> targets;
  targets.reserve(chunk.waypoints.size());
  Eigen::VectorXd seed = q_start;
  for (const Waypoint& w : chunk.waypoints) {
    seed = robot.inverse_kinematics(w.X_BE, seed, ik).q;
    targets.push_back(seed);
  }
  return targets;
}

}  // namespace cavla
