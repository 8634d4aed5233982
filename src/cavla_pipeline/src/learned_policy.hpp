#pragma once
// Private to `cavla` (with cavla_core): a trained CavlaPolicy driving the bench, as the paper's
// loop runs it: the narrative and entities once per task; every step the tracked ROI, the
// policy's chunk, and the chunk smoothed from the measured state into a joint trajectory.

#include <cavla_common/episode.hpp>
#include <cavla_sim/evaluation.hpp>
#include <cavla_sim/policy.hpp>
#include <memory>
#include <string>

namespace cavla::cli {

/// A factory of bench policies for `checkpoint` (a CavlaPolicy directory).
PolicyFactory learned_policy_factory(const std::string& checkpoint, const std::string& catalog_path,
                                     const std::string& lexicon_path);

/// Open-loop prediction along a recorded demo: at every step the policy reads the recorded
/// frames and state and predicts a chunk; row t + 1 is its first waypoint (row 0 is the
/// recording's), as T x 8 [x y z qw qx qy qz gripper] for `cavla replay --policy`.
RowMatrixXd predict_waypoints(const std::string& checkpoint, const EpisodeFileInfo& info, const Episode& demo,
                              const RobotModel& robot, const std::string& catalog_path,
                              const std::string& lexicon_path);

}  // namespace cavla::cli
