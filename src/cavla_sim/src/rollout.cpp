#include "cavla_sim/rollout.hpp"

#include <cavla_common/rotation.hpp>
#include <cmath>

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

RolloutResult run_rollout(Simulation& sim, const TaskSpec& task, Policy& policy, const RolloutOptions& options,
                          const FrameCallback& on_frames) {
  RolloutResult result;
  const bool render = options.render || options.record || policy.needs_images();
  policy.reset(task, sim);
  Recorder recorder;
  const int substeps = std::max(1, static_cast<int>(std::lround(options.control_period_s / sim.timestep_s())));
  double finished_at = -1.0;
  for (int step = 0; step < options.max_steps; ++step) {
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
    if (cmd.hold && !cmd.trajectory) sim.hold();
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
        result.failure = "the policy finished but the goals do not hold";
        break;
      }
    }
    sim.step(substeps);
  }
  if (!result.success && result.failure.empty()) {
    result.failure = "no success within " + std::to_string(options.max_steps) + " steps";
  }
  if (options.record) result.episode = recorder.episode(result.success);
  return result;
}

}  // namespace cavla
