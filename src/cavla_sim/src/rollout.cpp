#include "cavla_sim/rollout.hpp"

#include <algorithm>
#include <cavla_common/rotation.hpp>
#include <cmath>
#include <cstdio>
#include <limits>

namespace cavla {
namespace {

/// The height of the object's lowest point (m, base frame) at pose X_BO: exact for a box (a
/// corner) and for a cylinder (an end's rim), the two shapes of the catalog besides the basket,
/// which is an open box.
double lowest_z_m(const PlacedObject& o, const Eigen::Isometry3d& X_BO) {
  const Eigen::Matrix3d& R = X_BO.linear();
  const double z0 = X_BO.translation().z(), h = o.size_m.z(), top = z0 + h * R(2, 2);
  if (o.shape == "cylinder") {
    // Each end is a circle of radius r about the axis: its lowest point is r * |axis x e_z| down.
    const double r = 0.5 * o.size_m.x(), down = r * std::sqrt(std::max(0.0, 1.0 - R(2, 2) * R(2, 2)));
    return std::min(z0, top) - down;
  }
  double lowest = std::numeric_limits<double>::infinity();
  for (double x : {-0.5, 0.5})
    for (double y : {-0.5, 0.5})
      for (double z : {0.0, 1.0})
        lowest = std::min(lowest, (X_BO * Eigen::Vector3d(x * o.size_m.x(), y * o.size_m.y(), z * h)).z());
  return lowest;
}

/// An object tilted at least this much (rad) no longer stands: 45 degrees.
constexpr double kKnockedOverRad = M_PI / 4.0;
/// Under this (rad) it stands as it started: 10 degrees.
constexpr double kStandingRad = M_PI / 18.0;
/// An object rests on an area when its lowest point is at most this far (m) above where it
/// started, on the table: higher, it stands on something else.
constexpr double kOnTheTableM = 0.02;

/// Per-step recording, turned into an Episode at the end.
struct Recorder {
  std::vector<RobotState> states;
  std::vector<Eigen::Vector2d> fingers;
  std::vector<double> gripper_closed;
  std::map<std::string, NdArray<std::uint8_t>> rgb;
  std::map<std::string, NdArray<float>> depth;
  std::map<std::string, NdArray<std::int32_t>> seg;

  void add(const Simulation& sim, const RobotState& s, const std::map<std::string, RgbdFrame>& frames) {
    states.push_back(s);
    fingers.push_back(sim.finger_positions_m());
    gripper_closed.push_back(sim.gripper_target_m() < 0.5 * sim.robot().gripper_max_width_m() ? 1.0 : 0.0);
    for (const auto& [name, f] : frames) {
      const std::size_t H = static_cast<std::size_t>(f.rgb.height), W = static_cast<std::size_t>(f.rgb.width);
      auto& r = rgb[name];
      r.shape = {states.size(), H, W, 3};
      r.data.insert(r.data.end(), f.rgb.data.begin(), f.rgb.data.end());
      auto& d = depth[name];
      d.shape = {states.size(), H, W};
      d.data.insert(d.data.end(), f.depth.data.begin(), f.depth.data.end());
      if (f.segmentation) {
        auto& g = seg[name];
        g.shape = {states.size(), H, W};
        g.data.insert(g.data.end(), f.segmentation->data.begin(), f.segmentation->data.end());
      }
    }
  }

  Episode episode(bool success) const {
    const Eigen::Index T = static_cast<Eigen::Index>(states.size());
    Episode e;
    resize_steps(e, T, states.empty() ? 7 : static_cast<int>(states.front().q.size()));
    for (Eigen::Index t = 0; t < T; ++t) {
      const auto k = static_cast<std::size_t>(t);
      e.joint_states.row(t) = states[k].q.transpose();
      set_step(e, t, states[k].X_BE, fingers[k], gripper_closed[k]);
    }
    set_delta_actions(e);
    if (T > 0) {
      e.dones.back() = 1;
      if (success) e.rewards(T - 1) = 1.0;
    }
    e.rgb = rgb;
    e.depth = depth;
    e.segmentation = seg;
    e.success = success;
    return e;
  }
};

}  // namespace

GoalProgress::GoalProgress(const Simulation& sim, const TaskSpec& task) {
  for (const Condition* atom : task.goal.atoms()) {
    if (atom->arguments.empty() || !task.find_object(atom->arguments.front())) continue;
    const std::string& name = atom->arguments.front();
    if (std::any_of(objects_.begin(), objects_.end(), [&](const Object& o) { return o.name == name; })) continue;
    const auto& placed = sim.scene().objects;
    const auto it = std::find_if(placed.begin(), placed.end(), [&](const PlacedObject& o) { return o.name == name; });
    if (it == placed.end()) continue;
    const Eigen::Isometry3d X_BO = sim.object_pose(name);
    Object o;
    o.name = name;
    o.placed = *it;
    o.p0_B = o.p_B = X_BO.translation();
    o.R0_B = X_BO.linear();
    o.lowest0_m = lowest_z_m(*it, X_BO);
    objects_.push_back(std::move(o));
  }
}

void GoalProgress::observe(const Simulation& sim) {
  for (Object& o : objects_) {
    const Eigen::Isometry3d X_BO = sim.object_pose(o.name);
    o.p_B = X_BO.translation();
    const double c = o.R0_B.col(2).dot(X_BO.linear().col(2));
    o.tilt_rad = std::acos(std::clamp(c, -1.0, 1.0));
    const double lift_m = lowest_z_m(o.placed, X_BO) - o.lowest0_m;
    o.max_lift_m = std::max(o.max_lift_m, lift_m);
    // Which area it rests on: a policy that carries an object to the wrong place is told apart
    // from one that drops it on the way.
    o.on_area.clear();
    for (const PlacedObject& a : sim.scene().objects) {
      if (a.shape != "area" || lift_m > kOnTheTableM) continue;
      const Eigen::Vector2d d = (o.p_B - a.X_BO.translation()).head<2>();
      if ((d.cwiseAbs().array() <= 0.5 * a.size_m.head<2>().array()).all()) o.on_area = a.name;
    }
    const bool touches = sim.gripper_touches(o.name);
    if (touches && !o.touched) {
      const Eigen::Isometry3d X_BE = sim.robot_state().X_BE;
      const Eigen::Vector3d d = X_BE.translation() - X_BO.translation();
      // The closing axis projected on the table: the offset a parallel grasp tolerates is along it.
      Eigen::Vector3d y = X_BE.linear().col(1);
      y.z() = 0.0;
      y = y.norm() > 1e-9 ? y.normalized() : Eigen::Vector3d::UnitY();
      const Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(y);
      const Eigen::Vector2d fingers = sim.finger_positions_m();
      o.first_touch = Object::Touch{d.dot(y), d.dot(x), d.z(), fingers.sum()};
    }
    o.touched = o.touched || touches;
  }
}

std::string GoalProgress::describe(const GoalReport& goals) const {
  std::string out;
  auto add = [&](const std::string& s) { out += (out.empty() ? "" : "; ") + s; };
  bool all_hold = true;
  for (const PredicateValue& p : goals.predicates) {
    if (!p.holds) add(p.atom + " does not hold"), all_hold = false;
  }
  if (all_hold && !goals.objects_at_rest) add("the goals hold but the objects are not at rest");
  for (const Object& o : objects_) {
    char line[480], pose[48], touch[200] = "";
    const double tilt_deg = o.tilt_rad * 180.0 / M_PI;
    if (o.tilt_rad < kStandingRad)
      std::snprintf(pose, sizeof pose, "standing");
    else
      std::snprintf(pose, sizeof pose,
                    o.tilt_rad < kKnockedOverRad ? "tilted %.0f deg" : "knocked over (tilted %.0f deg)", tilt_deg);
    if (o.first_touch) {
      std::snprintf(touch, sizeof touch,
                    ", first touched with the TCP %.1f cm along the fingers' axis and %.1f across from its axis, "
                    "%.1f cm below its top, the fingers %.1f cm apart",
                    100.0 * o.first_touch->along_m, 100.0 * o.first_touch->across_m,
                    100.0 * (o.placed.size_m.z() - o.first_touch->up_m), 100.0 * o.first_touch->opening_m);
    }
    const std::string on = o.on_area.empty() ? "" : ", on " + o.on_area;
    std::snprintf(line, sizeof line, "%s %s, lifted %.1f cm at most, ends %.1f cm from its start, %s%s%s",
                  o.name.c_str(), o.touched ? "touched by the fingers" : "never touched by the fingers",
                  100.0 * o.max_lift_m, 100.0 * (o.p_B - o.p0_B).norm(), pose, on.c_str(), touch);
    add(line);
  }
  return out;
}

std::string GoalProgress::out_of_steps(int max_steps, const GoalReport& goals, std::optional<int> held_steps) const {
  std::string out = "no success within " + std::to_string(max_steps) + " steps: " + describe(goals);
  if (held_steps) out += "; the arm held at " + std::to_string(*held_steps) + " of them";
  return out;
}

RolloutResult run_rollout(Simulation& sim, const TaskSpec& task, Policy& policy, const RolloutOptions& options,
                          const FrameCallback& on_frames) {
  RolloutResult result;
  const bool render = options.render || options.record || policy.needs_images();
  policy.reset(task, sim);
  Recorder recorder;
  const int substeps = std::max(1, static_cast<int>(std::lround(options.control_period_s / sim.timestep_s())));
  double finished_at = -1.0;
  GoalProgress progress(sim, task);
  int held = 0;  // steps the policy asked to hold the arm
  for (int step = 0; step < options.max_steps; ++step) {
    progress.observe(sim);
    Observation obs;
    obs.stamp_s = sim.time_s();
    obs.robot = sim.robot_state();
    if (render) {
      for (const CameraModel& c : sim.scene().cameras) obs.frames[c.name] = sim.render(c.name, c.width, c.height);
    }
    if (options.record) recorder.add(sim, obs.robot, obs.frames);
    if (on_frames) on_frames(step, obs.frames);
    result.steps = step + 1;
    result.goals = sim.evaluate_goals(task);
    if (result.goals.success) {
      result.success = true;
      break;
    }
    const PolicyCommand cmd = policy.act(obs, sim);
    if (cmd.hold && !cmd.trajectory) sim.hold(), ++held;
    for (const CommandResult& c : {cmd.trajectory ? sim.command_trajectory(*cmd.trajectory) : CommandResult{},
                                   cmd.gripper_width_m ? sim.command_gripper(*cmd.gripper_width_m) : CommandResult{}}) {
      if (c.ok()) continue;
      if (result.refused_commands++ == 0) result.first_refusal = c.message;
    }
    if (!policy.failure().empty()) {
      result.failure = policy.failure();
      break;
    }
    if (policy.finished() && !sim.trajectory_active()) {
      if (finished_at < 0.0) finished_at = sim.time_s();
      if (sim.time_s() - finished_at > options.settle_s) {
        result.failure = "the policy finished but the goals do not hold: " + progress.describe(result.goals);
        break;
      }
    }
    sim.step(substeps);
  }
  if (!result.success && result.failure.empty()) {
    result.failure = progress.out_of_steps(options.max_steps, result.goals, held);
    if (const std::string r = policy.remarks(); !r.empty()) result.failure += "; the policy: " + r;
  }
  if (options.record) result.episode = recorder.episode(result.success);
  return result;
}

}  // namespace cavla
