#pragma once
/// @file rollout.hpp
/// One bench episode: a policy drives a Simulation at the control rate until the task's goals
/// hold or the step budget runs out, optionally recorded as an Episode in the design brief's
/// HDF5 layout (20 Hz RGB, depth and segmentation of every camera, proprioception, LIBERO-style
/// delta actions, absolute waypoints).
///
/// @code
///   cavla::Simulation sim(scene, robot, robot.rest_posture());
///   cavla::ScriptedExpert expert(robot);
///   cavla::RolloutOptions options;
///   options.record = true;
///   const cavla::RolloutResult r = cavla::run_rollout(sim, task, expert, options);
///   if (r.success) writer.write(r.episode);
/// @endcode

#include <cavla_common/episode.hpp>
#include <functional>
#include <map>
#include <string>

#include "cavla_sim/policy.hpp"
#include "cavla_sim/simulation.hpp"

namespace cavla {

struct RolloutOptions {
  double control_period_s = 0.05;  ///< 20 Hz
  int max_steps = 600;             ///< control steps before the episode counts as failed
  bool record = false;             ///< fill RolloutResult::episode
  bool render = false;    ///< render every camera at every step (forced by record and by policies that need images)
  double settle_s = 1.5;  ///< after the policy has finished, time allowed for the goals to settle
};

struct RolloutResult {
  bool success = false;
  int steps = 0;        ///< control steps taken
  std::string failure;  ///< why it failed (policy failure, budget), empty on success
  GoalReport goals;     ///< at the last step
  int refused_commands = 0;
  std::string first_refusal;  ///< the controller's message for the first refused command
  Episode episode;            ///< when recording
};

/// Called at every control step with the frames rendered for it (none unless the rollout renders).
using FrameCallback = std::function<void(int step, const std::map<std::string, RgbdFrame>& frames)>;

/// Runs one episode. Cameras come from the simulation's scene, at their CameraModel size.
RolloutResult run_rollout(Simulation& sim, const TaskSpec& task, Policy& policy, const RolloutOptions& options,
                          const FrameCallback& on_frames = {});

}  // namespace cavla
