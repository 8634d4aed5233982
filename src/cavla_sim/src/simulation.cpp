#include "cavla_sim/simulation.hpp"

#include <algorithm>
#include <cavla_common/interpolation.hpp>
#include <cavla_common/rotation.hpp>
#include <cmath>
#include <set>
#include <sstream>

#include "cavla_sim/errors.hpp"
#include "render_core.hpp"

namespace cavla {
namespace {

int require_id(const mjModel* m, mjtObj type, const std::string& name, const char* what) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw SimError(std::string("the scene has no ") + what + " '" + name + "'");
  return id;
}

}  // namespace

const char* to_string(CommandStatus s) {
  switch (s) {
    case CommandStatus::kAccepted:
      return "accepted";
    case CommandStatus::kRefused:
      return "refused";
  }
  return "unknown";
}

struct Simulation::Impl {
  Scene scene;
  RobotModel robot;
  SimulationOptions options;
  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::unique_ptr<detail::RenderCore> renderer;

  std::vector<int> arm_qpos, arm_dof, arm_actuator;
  std::vector<int> finger_qpos, finger_actuator;
  std::set<int> finger_bodies;
  int tcp_site = -1;

  // Controller state.
  std::optional<Trajectory> trajectory;
  double trajectory_start_s = 0.0;
  std::size_t cursor = 0;                     // sample index of the last lookup (time only moves forward)
  Eigen::VectorXd q_hold, dq_hold, ddq_hold;  // without a trajectory: hold (or an external setpoint)
  double gripper_target_m = 0.08;             // total width
  bool gripper_override = false;
  Eigen::VectorXd q_ref, dq_ref, ddq_ref;
  std::vector<double> a_full, f_full;

  Impl(const Scene& s, const RobotModel& r, const SimulationOptions& o) : scene(s), robot(r), options(o) {}
  ~Impl() {
    renderer.reset();
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }

  int n() const { return static_cast<int>(arm_qpos.size()); }

  Eigen::VectorXd q() const {
    Eigen::VectorXd out(n());
    for (int i = 0; i < n(); ++i) out(i) = d->qpos[arm_qpos[i]];
    return out;
  }
  Eigen::VectorXd dq() const {
    Eigen::VectorXd out(n());
    for (int i = 0; i < n(); ++i) out(i) = d->qvel[arm_dof[i]];
    return out;
  }

  /// The reference at the current time; ends the trajectory after its last sample.
  void update_reference() {
    q_ref = q_hold;
    dq_ref = dq_hold;
    ddq_ref = ddq_hold;
    if (!trajectory) return;
    dq_ref.setZero(n());
    ddq_ref.setZero(n());
    const auto& samples = trajectory->samples;
    const double tau = d->time - trajectory_start_s;
    if (tau >= samples.back().t_s) {
      q_hold = samples.back().q;
      dq_hold.setZero(n());
      ddq_hold.setZero(n());
      q_ref = q_hold;
      if (!gripper_override) gripper_target_m = samples.back().gripper > 0.5 ? 0.0 : robot.gripper_max_width_m();
      trajectory.reset();
      return;
    }
    while (cursor + 1 < samples.size() && samples[cursor + 1].t_s <= tau) ++cursor;
    const TrajectorySample& a = samples[cursor];
    if (tau < a.t_s) {  // before the first sample: hold it
      q_ref = a.q;
      return;
    }
    const TrajectorySample& b = samples[cursor + 1];
    const double T = b.t_s - a.t_s;
    for (int i = 0; i < n(); ++i) {
      quintic_hermite(a.q(i), a.dq(i), a.ddq(i), b.q(i), b.dq(i), b.ddq(i), T, tau - a.t_s, q_ref(i), dq_ref(i),
                      ddq_ref(i));
    }
    if (!gripper_override) gripper_target_m = a.gripper > 0.5 ? 0.0 : robot.gripper_max_width_m();
  }

  /// Computed torque: tau = M (ddq_ref + kp e + kd de) + bias. Needs mj_step1's M and bias.
  void control() {
    update_reference();
    const Eigen::VectorXd e = q_ref - q(), de = dq_ref - dq();
    std::fill(a_full.begin(), a_full.end(), 0.0);
    for (int i = 0; i < n(); ++i) {
      a_full[arm_dof[i]] = ddq_ref(i) + options.kp_1_s2 * e(i) + options.kd_1_s * de(i);
    }
    mj_mulM(m, d, f_full.data(), a_full.data());
    for (int i = 0; i < n(); ++i) d->ctrl[arm_actuator[i]] = f_full[arm_dof[i]] + d->qfrc_bias[arm_dof[i]];
    // Fingers: ramp the servo set-points toward the target at the gripper's speed.
    const double per_finger = std::clamp(0.5 * gripper_target_m, 0.0, 0.5 * robot.gripper_max_width_m());
    const double step = options.gripper_speed_m_s * m->opt.timestep;
    for (int a : finger_actuator) d->ctrl[a] += std::clamp(per_finger - d->ctrl[a], -step, step);
  }

  void step() {
    const double t = d->time;
    mj_step1(m, d);
    control();
    mj_step2(m, d);
    // MuJoCo resets the whole state (time 0, the arm at its reference) on a non-finite position,
    // velocity or acceleration, and zeroes a non-finite control; going on would teleport the arm
    // and rewind the clock under the controller.
    static constexpr std::pair<int, const char*> kBad[] = {{mjWARN_BADQACC, "acceleration"},
                                                           {mjWARN_BADQVEL, "velocity"},
                                                           {mjWARN_BADQPOS, "position"},
                                                           {mjWARN_BADCTRL, "control of actuator"}};
    for (const auto& [warning, what] : kBad) {
      if (d->warning[warning].number == 0) continue;
      const int index = d->warning[warning].lastinfo;
      d->warning[warning].number = 0;
      std::ostringstream why;
      why << "the simulation went unstable at t = " << t << " s (a non-finite or huge " << what << " " << index;
      if (warning != mjWARN_BADCTRL && index >= 0 && index < m->nv) {
        const char* body = mj_id2name(m, mjOBJ_BODY, m->dof_bodyid[index]);
        why << ", a degree of freedom of " << (body ? body : "an unnamed body");
      }
      why << "): the episode ends";
      throw SimUnstable(why.str());
    }
  }

  int object_body(const std::string& name) const {
    const int id = mj_name2id(m, mjOBJ_BODY, name.c_str());
    bool is_object = false;
    for (const auto& o : scene.objects) is_object = is_object || o.name == name;
    if (id < 0 || !is_object) throw SimError("unknown object '" + name + "'");
    return id;
  }

  const PlacedObject& placed(const std::string& name) const {
    for (const auto& o : scene.objects) {
      if (o.name == name) return o;
    }
    throw SimError("unknown object '" + name + "'");
  }
};

Simulation::Simulation(const Scene& scene, const RobotModel& robot, const Eigen::VectorXd& q_initial,
                       const SimulationOptions& options)
    : impl_(std::make_unique<Impl>(scene, robot, options)) {
  Impl& s = *impl_;
  if (scene.arm_joints.empty()) throw SimError("the scene has no arm: build it with a RobotModel");
  if (scene.arm_joints != robot.joint_names()) {
    throw SimError("the scene's arm joints are not the robot model's joints (was the scene built for '" + robot.name() +
                   "'?)");
  }
  if (q_initial.size() != robot.num_joints() || !q_initial.allFinite()) {
    throw SimError("initial posture: expected " + std::to_string(robot.num_joints()) + " finite joint positions");
  }
  s.m = detail::compile_mjcf(scene.mjcf);
  s.d = mj_makeData(s.m);
  for (const auto& j : scene.arm_joints) {
    const int id = require_id(s.m, mjOBJ_JOINT, j, "joint");
    s.arm_qpos.push_back(s.m->jnt_qposadr[id]);
    s.arm_dof.push_back(s.m->jnt_dofadr[id]);
    s.arm_actuator.push_back(require_id(s.m, mjOBJ_ACTUATOR, j + "_motor", "actuator"));
  }
  for (const auto& j : scene.finger_joints) {
    const int id = require_id(s.m, mjOBJ_JOINT, j, "joint");
    s.finger_qpos.push_back(s.m->jnt_qposadr[id]);
    s.finger_actuator.push_back(require_id(s.m, mjOBJ_ACTUATOR, j + "_servo", "actuator"));
    s.finger_bodies.insert(s.m->jnt_bodyid[id]);
  }
  s.tcp_site = require_id(s.m, mjOBJ_SITE, "tcp", "site");
  for (int i = 0; i < s.n(); ++i) s.d->qpos[s.arm_qpos[i]] = q_initial(i);
  const double open = 0.5 * robot.gripper_max_width_m();
  for (int q : s.finger_qpos) s.d->qpos[q] = open;
  for (int a : s.finger_actuator) s.d->ctrl[a] = open;
  s.q_hold = q_initial;
  s.dq_hold = s.ddq_hold = Eigen::VectorXd::Zero(q_initial.size());
  s.gripper_target_m = robot.gripper_max_width_m();
  s.a_full.assign(static_cast<size_t>(s.m->nv), 0.0);
  s.f_full.assign(static_cast<size_t>(s.m->nv), 0.0);
  mj_forward(s.m, s.d);
  s.update_reference();
  if (options.rendering) {
    s.renderer = std::make_unique<detail::RenderCore>(s.m, s.d, options.max_render_width, options.max_render_height);
  }
}

Simulation::~Simulation() = default;

double Simulation::time_s() const { return impl_->d->time; }
double Simulation::timestep_s() const { return impl_->m->opt.timestep; }

void Simulation::step(int steps) {
  for (int i = 0; i < steps; ++i) impl_->step();
}

void Simulation::advance(double duration_s) { step(static_cast<int>(std::lround(duration_s / timestep_s()))); }

CommandResult Simulation::command_trajectory(const Trajectory& trajectory) {
  Impl& s = *impl_;
  auto refuse = [&](const std::string& why) {
    hold();
    return CommandResult{CommandStatus::kRefused, "trajectory refused: " + why};
  };
  if (trajectory.samples.empty()) return refuse("it has no samples");
  if (trajectory.joint_names != s.robot.joint_names()) {
    std::string names;
    for (const auto& j : s.robot.joint_names()) names += (names.empty() ? "" : ", ") + j;
    return refuse("its joint names are not the arm's (" + names + ")");
  }
  try {
    trajectory.validate();
  } catch (const InvalidArgument& e) {
    return refuse(e.what());
  }
  const Limits& limits = s.robot.limits();
  for (std::size_t k = 0; k < trajectory.samples.size(); ++k) {
    const TrajectorySample& p = trajectory.samples[k];
    if (p.t_s < 0.0) return refuse("sample 0 has a negative time " + std::to_string(p.t_s));
    for (int i = 0; i < s.n(); ++i) {
      std::ostringstream why;
      if (p.q(i) < limits.position_min_rad(i) - 1e-3 || p.q(i) > limits.position_max_rad(i) + 1e-3) {
        why << "sample " << k << ": " << s.robot.joint_names()[static_cast<size_t>(i)] << " position " << p.q(i)
            << " rad is outside [" << limits.position_min_rad(i) << ", " << limits.position_max_rad(i) << "]";
      } else if (std::abs(p.dq(i)) > limits.velocity_rad_s(i) * s.options.limit_tolerance) {
        why << "sample " << k << ": " << s.robot.joint_names()[static_cast<size_t>(i)] << " velocity " << p.dq(i)
            << " rad/s exceeds the limit " << limits.velocity_rad_s(i);
      }
      if (!why.str().empty()) return refuse(why.str());
    }
  }
  // As ros2_control's controller does, compare with the measured state: the trajectory will
  // take over from where the arm is.
  const double deviation = (trajectory.samples.front().q - s.q()).cwiseAbs().maxCoeff();
  if (deviation > s.options.max_start_deviation_rad) {
    std::ostringstream why;
    why << "it starts " << deviation << " rad from the arm's measured position (at most "
        << s.options.max_start_deviation_rad << ")";
    return refuse(why.str());
  }
  s.trajectory = trajectory;
  s.trajectory_start_s = s.d->time;
  s.cursor = 0;
  s.gripper_override = false;
  return {};
}

CommandResult Simulation::command_gripper(double width_m) {
  Impl& s = *impl_;
  if (!std::isfinite(width_m) || width_m < 0.0 || width_m > s.robot.gripper_max_width_m() + 1e-9) {
    std::ostringstream why;
    why << "gripper command refused: width " << width_m << " m is outside [0, " << s.robot.gripper_max_width_m() << "]";
    return {CommandStatus::kRefused, why.str()};
  }
  s.gripper_target_m = width_m;
  s.gripper_override = true;
  return {};
}

void Simulation::hold() {
  impl_->trajectory.reset();
  impl_->q_hold = impl_->q();
  impl_->dq_hold.setZero(impl_->n());
  impl_->ddq_hold.setZero(impl_->n());
}

void Simulation::command_setpoint(const Eigen::VectorXd& q, const Eigen::VectorXd& dq, const Eigen::VectorXd& ddq) {
  Impl& s = *impl_;
  if (q.size() != s.n() || dq.size() != s.n() || ddq.size() != s.n()) {
    throw SimError("setpoint: expected " + std::to_string(s.n()) + " joints, got " + std::to_string(q.size()) + ", " +
                   std::to_string(dq.size()) + ", " + std::to_string(ddq.size()));
  }
  if (!q.allFinite() || !dq.allFinite() || !ddq.allFinite()) throw SimError("setpoint: a value is not finite");
  s.trajectory.reset();
  s.q_hold = q;
  s.dq_hold = dq;
  s.ddq_hold = ddq;
}

bool Simulation::trajectory_active() const { return impl_->trajectory.has_value(); }
Eigen::VectorXd Simulation::reference_q() const { return impl_->q_ref; }
double Simulation::gripper_target_m() const { return impl_->gripper_target_m; }

RobotState Simulation::robot_state() const {
  const Impl& s = *impl_;
  RobotState r;
  r.stamp_s = s.d->time;
  r.q = s.q();
  r.dq = s.dq();
  const int site = s.tcp_site;
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = s.d->site_xmat[9 * site + i];
  r.X_BE.linear() = R;
  r.X_BE.translation() =
      Eigen::Vector3d(s.d->site_xpos[3 * site], s.d->site_xpos[3 * site + 1], s.d->site_xpos[3 * site + 2]);
  r.V_BE = s.robot.jacobian(r.q) * r.dq;
  r.gripper_width_m = finger_positions_m().sum();
  return r;
}

Eigen::Vector2d Simulation::finger_positions_m() const {
  const Impl& s = *impl_;
  Eigen::Vector2d f = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < s.finger_qpos.size() && i < 2; ++i) f(static_cast<int>(i)) = s.d->qpos[s.finger_qpos[i]];
  return f;
}

const Scene& Simulation::scene() const { return impl_->scene; }
const RobotModel& Simulation::robot() const { return impl_->robot; }

Eigen::Isometry3d Simulation::object_pose(const std::string& name) const {
  const Impl& s = *impl_;
  const int b = s.object_body(name);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(s.d->xpos[3 * b], s.d->xpos[3 * b + 1], s.d->xpos[3 * b + 2]);
  X.linear() =
      Eigen::Quaterniond(s.d->xquat[4 * b], s.d->xquat[4 * b + 1], s.d->xquat[4 * b + 2], s.d->xquat[4 * b + 3])
          .toRotationMatrix();
  return X;
}

Vector6d Simulation::object_velocity(const std::string& name) const {
  const Impl& s = *impl_;
  const int b = s.object_body(name);
  double v[6];
  mj_objectVelocity(s.m, s.d, mjOBJ_BODY, b, v, 0);  // world-aligned [angular; linear]
  Vector6d out;
  for (int i = 0; i < 6; ++i) out(i) = v[i];
  return out;
}

bool Simulation::gripper_touches(const std::string& name) const {
  const Impl& s = *impl_;
  const int b = s.object_body(name);
  for (int i = 0; i < s.d->ncon; ++i) {
    const int b1 = s.m->geom_bodyid[s.d->contact[i].geom1], b2 = s.m->geom_bodyid[s.d->contact[i].geom2];
    if ((b1 == b && s.finger_bodies.count(b2)) || (b2 == b && s.finger_bodies.count(b1))) return true;
  }
  return false;
}

GoalReport Simulation::evaluate_goals(const TaskSpec& task) const {
  GoalReport report;
  std::vector<std::string> moved;
  // An object's support or container: a footprint (centre, half extents) and the height band
  // its base must be in.
  struct Place {
    Eigen::Vector2d centre, half;
    double z_lo, z_hi;
  };
  auto object_place = [&](const std::string& name, bool inside) {
    const PlacedObject& o = impl_->placed(name);
    const Eigen::Vector3d p = object_pose(name).translation();
    Place place{p.head<2>(), 0.5 * o.size_m.head<2>(), 0.0, 0.0};
    if (o.shape == "basket" || inside) {
      place.half -= Eigen::Vector2d::Constant(0.006);  // inside the walls
      place.z_lo = p.z() - 0.01;
      place.z_hi = p.z() + 0.8 * o.size_m.z();
    } else {
      const double top = p.z() + o.size_m.z();
      place.z_lo = top - 0.01;
      place.z_hi = top + 0.02;
    }
    return place;
  };
  auto resolve = [&](const std::string& where, bool inside, std::vector<Place>& out) {
    for (const auto& o : impl_->scene.objects) {
      if (o.name == where) {
        out.push_back(object_place(where, inside));
        return;
      }
    }
    const Region* r = task.find_region(where);
    if (!r) throw SimError(task.source + ": goal location '" + where + "' is neither an object nor a region");
    for (const auto& o : impl_->scene.objects) {
      if (o.name == r->target) {
        out.push_back(object_place(o.name, inside));
        return;
      }
    }
    for (const auto& range : r->ranges) {  // a table region, in the table frame
      const Eigen::Vector2d lo(range[0], range[1]), hi(range[2], range[3]);
      out.push_back({impl_->scene.table_centre_m + 0.5 * (lo + hi), 0.5 * (hi - lo), -0.01, 0.02});
    }
    if (out.empty()) throw SimError(task.source + ": goal region '" + where + "' has no ranges and no object");
  };
  for (const GoalAtom& g : goal_atoms(task)) {
    std::vector<Place> places;
    resolve(g.location, g.predicate == "In", places);
    const Eigen::Vector3d p = object_pose(g.object).translation();
    bool holds = false;
    for (const Place& pl : places) {
      holds = holds || (((p.head<2>() - pl.centre).cwiseAbs().array() <= pl.half.array()).all() && p.z() >= pl.z_lo &&
                        p.z() <= pl.z_hi);
    }
    report.predicates.push_back({g.text, holds});
    moved.push_back(g.object);
  }
  report.objects_at_rest = true;
  for (const auto& name : moved) {
    const Vector6d v = object_velocity(name);
    report.objects_at_rest =
        report.objects_at_rest && v.tail<3>().norm() < 0.02 && v.head<3>().norm() < 0.5 && !gripper_touches(name);
  }
  report.success = report.objects_at_rest;
  for (const auto& p : report.predicates) report.success = report.success && p.holds;
  return report;
}

std::vector<double> Simulation::physics_state() const {
  const Impl& s = *impl_;
  std::vector<double> out{s.d->time};
  out.insert(out.end(), s.d->qpos, s.d->qpos + s.m->nq);
  out.insert(out.end(), s.d->qvel, s.d->qvel + s.m->nv);
  out.insert(out.end(), s.d->ctrl, s.d->ctrl + s.m->nu);
  return out;
}

RgbdFrame Simulation::render(const std::string& camera, int width, int height) {
  if (!impl_->renderer) throw SimError("rendering is off in this simulation (SimulationOptions::rendering)");
  return impl_->renderer->render(camera, width, height);
}

CameraModel Simulation::camera_model(const std::string& camera, int width, int height) const {
  return detail::camera_model(impl_->m, impl_->d, camera, width, height);
}

const std::string& Simulation::render_backend() const {
  if (!impl_->renderer) throw SimError("rendering is off in this simulation (SimulationOptions::rendering)");
  return impl_->renderer->backend();
}

const std::vector<std::string>& Simulation::segment_names() const {
  if (!impl_->renderer) throw SimError("rendering is off in this simulation (SimulationOptions::rendering)");
  return impl_->renderer->segment_names();
}

}  // namespace cavla
