#include "cavla_sim/rollout.hpp"

#include <algorithm>
#include <cavla_common/rotation.hpp>
#include <cmath>
#include <cstdio>

namespace cavla {
namespace {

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
    const Eigen::Vector3d p = sim.object_pose(name).translation();
    objects_.push_back({name, p, p, 0.0, false});
  }
}

void GoalProgress::observe(const Simulation& sim) {
  for (Object& o : objects_) {
    o.p_B = sim.object_pose(o.name).translation();
    o.max_lift_m = std::max(o.max_lift_m, o.p_B.z() - o.p0_B.z());
    o.touched = o.touched || sim.gripper_touches(o.name);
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
    char line[160];
    std::snprintf(line, sizeof line, "%s %s, lifted %.1f cm at most, ends %.1f cm from its start", o.name.c_str(),
                  o.touched ? "touched by the fingers" : "never touched by the fingers", 100.0 * o.max_lift_m,
                  100.0 * (o.p_B - o.p0_B).norm());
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
  }
  if (options.record) result.episode = recorder.episode(result.success);
  return result;
}

}  // namespace cavla
