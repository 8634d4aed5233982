#pragma once
/// @file expert.hpp
/// The scripted pick-and-place expert. For every goal atom (On X Y) or (In X Y), in order:
/// approach above X, descend, close, lift, move above Y, descend, open, retreat. Straight
/// segments are minimum-jerk Cartesian waypoints smoothed into joint trajectories with
/// cavla_waypoints' WaypointSmoother; the transfer between objects is planned by its Reacher
/// around the other objects (ground-truth boxes from the bench as the occupancy map).
/// It plans each segment from the arm's measured state when the previous one has ended.
///
/// It can take over mid-task, from wherever a policy left the arm (DAgger's labels, `sim
/// generate --lead-policy`): with the open gripper already above the grasp it descends
/// straight; started against an object it backs off upwards once before reaching; with the
/// first object already in the closed fingers it carries it on (lowering straight when it is
/// already beside the place).

#include <cavla_waypoints/reach.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <memory>
#include <string>
#include <vector>

#include "cavla_sim/policy.hpp"

namespace cavla {

struct ExpertOptions {
  double speed_m_s = 0.25;          ///< mean Cartesian speed of straight segments
  double approach_height_m = 0.10;  ///< above the grasp / place pose
  double carry_clearance_m = 0.06;  ///< held object above the tallest other object
  double grasp_depth_m = 0.028;     ///< TCP below a tall object's top
  double close_time_s = 0.6;        ///< wait for the fingers to close
  double open_time_s = 0.4;
  double release_drop_m = 0.008;  ///< object base above its support when released
  std::uint64_t seed = 1;         ///< OMPL's seed (first Reacher of the process)
};

class ScriptedExpert : public Policy {
 public:
  ScriptedExpert(const RobotModel& robot, const ExpertOptions& options = {});
  ~ScriptedExpert() override;

  std::string name() const override { return "expert"; }
  bool needs_images() const override { return false; }
  void reset(const TaskSpec& task, const Simulation& privileged) override;
  PolicyCommand act(const Observation& observation, const Simulation& privileged) override;
  bool finished() const override;
  std::string failure() const override;
  /// Where the script is, e.g. "pick 1/2 soda_can_1: lift".
  std::string status() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
