#pragma once
/// @file policy.hpp
/// What drives the arm in a bench episode: the scripted expert here, the learned policy in
/// cavla_core. The rollout calls `act` at the control rate (20 Hz by default).

#include <cavla_common/task.hpp>
#include <cavla_common/types.hpp>
#include <map>
#include <optional>
#include <string>

namespace cavla {

class Simulation;

/// What a policy sees at one control step.
struct Observation {
  double stamp_s = 0.0;
  RobotState robot;
  std::map<std::string, RgbdFrame> frames;  ///< by camera name; empty when the rollout does not render
};

/// What a policy asks for. Empty fields leave the controller as it is.
struct PolicyCommand {
  std::optional<Trajectory> trajectory;  ///< replaces the running one from now
  std::optional<double> gripper_width_m;
  /// Without a trajectory: stop the running one and hold the posture (a refused step), as the
  /// deployed loop's controller does; otherwise the running trajectory goes on.
  bool hold = false;
};

class Policy {
 public:
  virtual ~Policy() = default;
  virtual std::string name() const = 0;
  /// Whether the rollout must render camera frames for this policy.
  virtual bool needs_images() const { return true; }
  /// Once per episode, before the first step. `privileged` is the bench's ground truth: the
  /// scripted expert reads object poses from it; a learned policy must not.
  virtual void reset(const TaskSpec& task, const Simulation& privileged) = 0;
  virtual PolicyCommand act(const Observation& observation, const Simulation& privileged) = 0;
  /// Whether the policy has nothing more to do (the expert after its script).
  virtual bool finished() const { return false; }
  /// Why the policy gave up, when it did (empty otherwise).
  virtual std::string failure() const { return {}; }
  /// The policy's own account of the episode so far, added to a failure's description when the
  /// steps run out (empty: nothing to add). The learned policy says where it stalled.
  virtual std::string remarks() const { return {}; }
};

}  // namespace cavla
