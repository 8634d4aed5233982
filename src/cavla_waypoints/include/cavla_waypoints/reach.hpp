#pragma once
/// @file reach.hpp
/// Collision-free reaching: an occupancy map from a point cloud in the base frame, capsule
/// checks of the arm against it, and joint-space planning with OMPL when the straight way is
/// blocked. The planned path is simplified, smoothed with the WaypointSmoother (joint targets)
/// and checked again on the dense 1 kHz samples.
///
/// @code
///   cavla::OccupancyStats stats;
///   const auto map = cavla::OccupancyMap::from_points(cloud_B, 0.02, &robot, &q_now, &stats);
///   cavla::Reacher reacher(robot);
///   cavla::ReachRequest request;
///   request.q_start = q_now;
///   request.X_BE_goal = X_BE_first_waypoint;
///   const cavla::ReachResult result = reacher.reach(request, map);
///   if (result.ok()) publish(result.trajectory);
/// @endcode

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cavla_common/types.hpp>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "cavla_waypoints/robot_model.hpp"
#include "cavla_waypoints/smoother.hpp"

namespace cavla {

/// What building an occupancy map kept and dropped.
struct OccupancyStats {
  std::size_t input_points = 0;
  std::size_t non_finite_dropped = 0;  ///< NaN or infinite points
  std::size_t robot_excluded = 0;      ///< points on the robot's own links
  std::size_t occupied_voxels = 0;
};

/// Occupied voxels of a point cloud in the base frame.
class OccupancyMap {
 public:
  /// Voxelizes `p_B` with edge `voxel_m`. When `robot` and `q` are given, points within the
  /// robot's capsules at q (plus `self_padding_m`) are excluded, with the fingers both open and
  /// closed: the arm sees itself in its cameras, whatever its gripper's opening. Non-finite points are dropped and
  /// counted. Throws WaypointsError on voxel_m <= 0.
  static OccupancyMap from_points(const std::vector<Eigen::Vector3d>& p_B, double voxel_m,
                                  const RobotModel* robot = nullptr, const Eigen::VectorXd* q = nullptr,
                                  OccupancyStats* stats = nullptr, double self_padding_m = 0.03);

  double voxel_m() const { return voxel_m_; }
  const std::vector<Eigen::Vector3d>& centers() const { return centers_; }  ///< voxel centres, m
  std::size_t size() const { return centers_.size(); }

  /// Calls `f(centre)` for every voxel whose bucket overlaps the box [lo, hi]; stops and
  /// returns true as soon as `f` does. Buckets are 8 voxels wide, so a query touches few.
  template <typename F>
  bool any_near(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, F&& f) const;

 private:
  static std::uint64_t bucket_key(const Eigen::Array3i& cell);
  double voxel_m_ = 0.02;
  double bucket_m_ = 0.16;
  std::vector<Eigen::Vector3d> centers_;
  std::unordered_map<std::uint64_t, std::vector<Eigen::Vector3d>> buckets_;
};

template <typename F>
bool OccupancyMap::any_near(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, F&& f) const {
  const Eigen::Array3i a = (lo / bucket_m_).array().floor().cast<int>(),
                       b = (hi / bucket_m_).array().floor().cast<int>();
  for (int x = a.x(); x <= b.x(); ++x) {
    for (int y = a.y(); y <= b.y(); ++y) {
      for (int z = a.z(); z <= b.z(); ++z) {
        const auto it = buckets_.find(bucket_key(Eigen::Array3i(x, y, z)));
        if (it == buckets_.end()) continue;
        for (const Eigen::Vector3d& c : it->second) {
          if (f(c)) return true;
        }
      }
    }
  }
  return false;
}

/// What a configuration comes too close to: the first capsule found within padding of a voxel.
struct Contact {
  std::string link;     ///< the capsule's link (Capsule::link)
  Eigen::Vector3d p_B;  ///< the occupied voxel's centre in the base frame, m
  double clearance_m;   ///< capsule surface to voxel centre, m (negative: the centre is inside)
  /// "link 'panda_link5' 0.4 cm from the voxel at (0.52, -0.10, 0.21) m".
  std::string to_string() const;
};

/// Capsules of the arm against an occupancy map, with padding.
class CollisionChecker {
 public:
  /// `check_end_effector` = false checks the arm's links only (Capsule::end_effector): the hand
  /// may come close to what it reaches for. `whole_arm_map`, when given, is checked by every
  /// capsule, the hand's included: what nothing may touch, such as a compound's object already
  /// placed. Both maps must outlive the checker.
  CollisionChecker(const RobotModel& robot, const OccupancyMap& map, double padding_m = 0.01,
                   bool check_end_effector = true, const OccupancyMap* whole_arm_map = nullptr);
  /// Whether any capsule at q comes within padding of an occupied voxel (voxels count as their
  /// circumscribed sphere, so nothing between sample points is missed within a voxel).
  bool collides(const Eigen::VectorXd& q) const { return first_contact(q).has_value(); }
  /// What makes `collides(q)` true, to say what is in the way; none when q is free.
  std::optional<Contact> first_contact(const Eigen::VectorXd& q) const;
  /// The smallest clearance at q of the checked capsules from the occupied voxels (capsule
  /// surface to a voxel's circumscribed sphere, m; negative where they overlap), or none when no
  /// voxel is within `up_to_m` of them: a checker with padding p finds q colliding exactly when
  /// clearance(q, p) has a value. The checker's own padding plays no part.
  std::optional<double> clearance(const Eigen::VectorXd& q, double up_to_m) const;
  /// Whether the straight joint-space segment q0-q1 collides, checked every `step_rad`.
  bool segment_collides(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, double step_rad = 0.01) const;
  /// The first segment of the chain q_start -> path[0] -> path[1] ... that collides (its index
  /// into `path`), or none when the whole chain is free.
  std::optional<std::size_t> path_collides(const Eigen::VectorXd& q_start, const std::vector<Eigen::VectorXd>& path,
                                           double step_rad = 0.01) const;
  std::size_t checks() const { return checks_; }

 private:
  const RobotModel& robot_;
  const OccupancyMap& map_;
  double padding_m_;
  bool check_end_effector_;
  const OccupancyMap* whole_arm_map_;
  mutable std::size_t checks_ = 0;
};

/// The padding a way to `q_goal` can keep. `padding_m` when the goal keeps it; else the goal's
/// own clearance less `margin_m`, when that is at least `min_padding_m`: the goal a task puts
/// beside an obstacle (a grasp next to a taller box) is then gone to with less clearance on the
/// way, instead of refused as in collision at every step. None when the goal comes closer than
/// min_padding_m + margin_m. Throws WaypointsError unless 0 <= min_padding_m <= padding_m and
/// margin_m >= 0.
std::optional<double> padding_to_goal(const CollisionChecker& checker, const Eigen::VectorXd& q_goal, double padding_m,
                                      double min_padding_m, double margin_m);

/// How floored_chunk raises its floor.
struct ChunkFloor {
  double step_m = 0.005;      ///< the floor rises above the chunk's end in steps of this (m, > 0) ...
  double max_raise_m = 0.03;  ///< ... up to this (m, >= step_m)
};

/// A chunk given a floor, and what its end then keeps.
struct FlooredChunk {
  ActionChunk chunk;  ///< no TCP target below the floor; orientations, times and gripper as given
  std::vector<Eigen::VectorXd> joint_targets;  ///< chained_ik of `chunk`
  double raise_m = 0.0;                        ///< the floor's height above the given chunk's end (m)
  double padding_m = 0.0;                      ///< padding_to_goal of the floored end (m)
};

/// For a chunk whose end comes closer to an obstacle than padding_to_goal allows (a grasp beside
/// a taller neighbour, the elbow or the wrist over its top): the chunk with a floor, no TCP
/// target below its end's height plus the least multiple of floor.step_m (up to
/// floor.max_raise_m) that gives the end padding_to_goal's clearance. A policy that asks again
/// at every step for the goal the loop refuses holds the arm for good; floored, the arm goes as
/// low as the rule lets it. None when no floor does (an obstacle above). Throws WaypointsError
/// for a chunk without waypoints, a floor that is not 0 < step_m <= max_raise_m, or what
/// padding_to_goal throws for.
std::optional<FlooredChunk> floored_chunk(const RobotModel& robot, const CollisionChecker& checker,
                                          const Eigen::VectorXd& q_start, const ActionChunk& chunk, double padding_m,
                                          double min_padding_m, double margin_m, const ChunkFloor& floor = {});

enum class ReachStatus {
  kDirect,   ///< the straight joint-space way was free; no planning needed
  kPlanned,  ///< planned around obstacles
  kTimeout,  ///< no path within the planning budget
  kStartInCollision,
  /// the start is past a joint limit (beyond the validator's tolerance, e.g. after a tracking
  /// overshoot): no trajectory from it passes validation, and OMPL rejects it as a start
  kStartOutOfLimits,
  kGoalInCollision,
  kGoalUnreachable,  ///< IK found no configuration for the goal pose
  kSmoothingFailed,  ///< a path was found but its smoothed trajectory collided or was refused
};
const char* to_string(ReachStatus s);

struct ReachRequest {
  // Current state (at rest).
  Eigen::VectorXd q_start;
  // Target: a pose (solved with IK from q_start) or a configuration.
  Eigen::Isometry3d X_BE_goal = Eigen::Isometry3d::Identity();
  std::optional<Eigen::VectorXd> q_goal;
  /// A pose goal's IK starts from q_start, then from the rest posture (a few seeds of its random
  /// restarts); when every solution they find collides, from this many random configurations
  /// (seeded) as well, keeping the free solution nearest q_start that is 0.05 rad inside every
  /// joint limit. Those land elsewhere on the arm's self-motion (the elbow up, say). >= 0.
  int random_ik_starts = 0;
  // Options.
  double planning_budget_s = 1.0;      ///< must be > 0
  std::string planner = "RRTConnect";  ///< RRTConnect, RRT, BiTRRT, PRM, KPIECE1
  double padding_m = 0.01;             ///< clearance kept from occupied voxels
  bool check_end_effector = true;      ///< false: the arm's links only (the hand may touch its target)
  /// What the hand keeps `padding_m` from as well as the links, whatever check_end_effector
  /// says (objects that are not its target).
  std::optional<OccupancyMap> whole_arm_obstacles;
  double max_joint_speed_fraction = 0.5;  ///< path timing: fraction of the velocity limits
};

struct ReachResult {
  ReachStatus status = ReachStatus::kTimeout;
  std::string message;
  std::vector<Eigen::VectorXd> path;  ///< simplified joint-space path, start to goal
  Eigen::VectorXd q_goal;
  Trajectory trajectory;        ///< smoothed, at rest at both ends (empty unless ok())
  bool collision_free = false;  ///< every dense sample checked
  double plan_time_ms = 0.0;    ///< OMPL solve + simplify
  double total_time_ms = 0.0;

  bool ok() const { return status == ReachStatus::kDirect || status == ReachStatus::kPlanned; }
};

class Reacher {
 public:
  /// `seed` seeds OMPL's random numbers; OMPL takes a seed once per process, before its first
  /// planner, so the first Reacher's seed holds for the whole process.
  explicit Reacher(RobotModel robot, std::uint64_t seed = 1);
  ~Reacher();
  /// Throws WaypointsError on bad input (a budget <= 0, a start of the wrong size, an unknown
  /// planner); every expected outcome is a status.
  ReachResult reach(const ReachRequest& request, const OccupancyMap& map) const;
  const RobotModel& robot() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla

namespace cavla {

/// A seeded cluttered tabletop for tests and benchmarks: a table point cloud, a wall of boxes
/// between a start and a goal pose on either side of it, and a few loose boxes. Poses keep the
/// TCP orientation of the rest posture (pointing down).
struct TabletopScene {
  Eigen::VectorXd q_start;                                         ///< collision-free start (IK of the start pose)
  Eigen::Isometry3d X_BE_goal;                                     ///< goal pose behind the wall
  std::vector<Eigen::Vector3d> cloud_B;                            ///< surface points of the table and boxes, m
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> boxes;  ///< (centre, half extents)

  static TabletopScene random(const RobotModel& robot, std::uint64_t seed);
};

}  // namespace cavla
