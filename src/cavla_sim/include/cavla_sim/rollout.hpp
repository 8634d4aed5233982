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
#include <optional>
#include <string>
#include <vector>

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
  int steps = 0;  ///< control steps taken
  /// Why it failed, empty on success. An episode out of steps says what became of its goal
  /// objects (GoalProgress::describe) and how many steps the policy held the arm.
  std::string failure;
  GoalReport goals;  ///< at the last step
  int refused_commands = 0;
  std::string first_refusal;  ///< the controller's message for the first refused command
  Episode episode;            ///< when recording
};

/// What an episode did to the objects its goal moves (each goal atom's first argument), for
/// the message of an episode that fails: whether the fingers touched each one, how high it was
/// lifted, where it ended and whether it still stands. Lift is that of the object's lowest
/// point, not of its frame: the frame is the base centre, which rises by half the object's
/// width when it is knocked over, and a toppled bottle would read as lifted 3 cm.
///
/// @code
///   cavla::GoalProgress progress(sim, task);
///   // every control step:
///   progress.observe(sim);
///   // at the end:
///   failure += ": " + progress.describe(sim.evaluate_goals(task));
///   // "(On soda_can_1 green_area_1) does not hold; soda_can_1 touched by the fingers, lifted
///   //  6.1 cm at most, ends 14.2 cm from its start, standing"
/// @endcode
class GoalProgress {
 public:
  /// Where each goal object starts.
  GoalProgress(const Simulation& sim, const TaskSpec& task);
  /// Once per control step.
  void observe(const Simulation& sim);
  /// The goal atoms that do not hold in `goals` (or that the objects are not at rest), then
  /// each goal object's touched, highest lift (of its lowest point, cm), distance from its start
  /// and how it ends: "standing" (tilted under 10 degrees), "tilted N deg" or "knocked over
  /// (tilted N deg)" from 45 degrees, then ", on AREA" when it rests on one of the scene's flat
  /// areas (its base centre over the area, its lowest point within 2 cm of where it started:
  /// set down there, not stacked), whether or not that is its goal's; for a touched one, where
  /// the TCP was at the first touch:
  /// from the object's axis along the fingers' closing axis and across it, and below the
  /// object's top (cm), and the fingers' opening (cm). A grasp that pushed an object over shows
  /// there whether the fingers landed on its top, and how far off to the side the TCP was.
  std::string describe(const GoalReport& goals) const;
  /// An episode's failure when its steps ran out: "no success within `max_steps` steps: "
  /// then describe(goals), then at how many of them the arm was held when that is known (in
  /// process; over DDS the policy side's log counts the holds).
  std::string out_of_steps(int max_steps, const GoalReport& goals, std::optional<int> held_steps) const;

 private:
  struct Object {
    std::string name;
    PlacedObject placed;      ///< its shape and size
    Eigen::Vector3d p0_B;     ///< at the start (m)
    Eigen::Vector3d p_B;      ///< at the last observe (m)
    Eigen::Matrix3d R0_B;     ///< orientation at the start
    double lowest0_m = 0.0;   ///< its lowest point's height at the start (m)
    double max_lift_m = 0.0;  ///< the highest its lowest point rose above lowest0_m
    double tilt_rad = 0.0;    ///< of its up axis from the start's, at the last observe
    bool touched = false;     ///< by the fingers, at any observed step
    /// At the first observed touch: the TCP from the object's base centre, along the fingers'
    /// closing axis (y of X_BE), across it (horizontal) and up (m), and the fingers' opening (m).
    struct Touch {
      double along_m = 0.0, across_m = 0.0, up_m = 0.0, opening_m = 0.0;
    };
    std::optional<Touch> first_touch;
    std::string on_area;  ///< the flat area it rests on at the last observe, if any
  };
  std::vector<Object> objects_;
};

/// Called at every control step with the frames rendered for it (none unless the rollout renders).
using FrameCallback = std::function<void(int step, const std::map<std::string, RgbdFrame>& frames)>;

/// Runs one episode. Cameras come from the simulation's scene, at their CameraModel size.
RolloutResult run_rollout(Simulation& sim, const TaskSpec& task, Policy& policy, const RolloutOptions& options,
                          const FrameCallback& on_frames = {});

}  // namespace cavla
