#include "cavla_waypoints/reach.hpp"

#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/geometric/planners/rrt/BiTRRT.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <sstream>
#include <unordered_set>

#include "cavla_common/logging.hpp"
#include "cavla_waypoints/errors.hpp"
#include "cavla_waypoints/validator.hpp"

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace cavla {
namespace {

double distance_to_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

constexpr double kPlanningMargin_m = 0.02;
/// A random IK start's solution keeps this far from every joint limit (rad).
constexpr double kIkLimitMarginRad = 0.05;

double elapsed_ms(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

const char* to_string(ReachStatus s) {
  switch (s) {
    case ReachStatus::kDirect:
      return "direct";
    case ReachStatus::kPlanned:
      return "planned";
    case ReachStatus::kTimeout:
      return "timeout";
    case ReachStatus::kStartInCollision:
      return "start_in_collision";
    case ReachStatus::kStartOutOfLimits:
      return "start_out_of_limits";
    case ReachStatus::kGoalInCollision:
      return "goal_in_collision";
    case ReachStatus::kGoalUnreachable:
      return "goal_unreachable";
    case ReachStatus::kSmoothingFailed:
      return "smoothing_failed";
  }
  return "unknown";
}

OccupancyMap OccupancyMap::from_points(const std::vector<Eigen::Vector3d>& p_B, double voxel_m, const RobotModel* robot,
                                       const Eigen::VectorXd* q, OccupancyStats* stats, double self_padding_m) {
  if (!(voxel_m > 0.0) || !std::isfinite(voxel_m)) {
    throw WaypointsError("occupancy map: voxel_m = " + std::to_string(voxel_m) + ": expected > 0");
  }
  OccupancyStats local;
  OccupancyStats& st = stats ? *stats : local;
  st = OccupancyStats{};
  st.input_points = p_B.size();
  std::vector<PlacedCapsule> self;
  if (robot && q) {
    // The fingers at both ends of their travel: a camera sees them closed as often as open,
    // and closed fingers left in the map would block the arm's own way down (apart by their
    // travel, 4 cm on the Panda, the two capsules and the padding cover all between).
    self = robot->placed_capsules(*q, 1.0);
    const std::vector<PlacedCapsule> closed = robot->placed_capsules(*q, 0.0);
    for (std::size_t i = 0; i < closed.size(); ++i) {
      if (!robot->capsules()[i].opening_L.isZero()) self.push_back(closed[i]);
    }
  }
  OccupancyMap map;
  map.voxel_m_ = voxel_m;
  std::unordered_set<std::uint64_t> seen;
  for (const Eigen::Vector3d& p : p_B) {
    if (!p.allFinite()) {
      ++st.non_finite_dropped;
      continue;
    }
    bool on_robot = false;
    for (const auto& c : self) {
      if (distance_to_segment(p, c.a_B, c.b_B) <= c.radius_m + self_padding_m) {
        on_robot = true;
        break;
      }
    }
    if (on_robot) {
      ++st.robot_excluded;
      continue;
    }
    const Eigen::Array3d cell = (p / voxel_m).array().floor();
    if (seen.insert(bucket_key(cell.cast<int>())).second) map.centers_.push_back((cell + 0.5).matrix() * voxel_m);
  }
  map.bucket_m_ = 8.0 * voxel_m;
  for (const Eigen::Vector3d& c : map.centers_) {
    map.buckets_[bucket_key((c / map.bucket_m_).array().floor().cast<int>())].push_back(c);
  }
  st.occupied_voxels = map.centers_.size();
  return map;
}

std::uint64_t OccupancyMap::bucket_key(const Eigen::Array3i& cell) {
  // 21 bits per axis around zero: +-10 km of 1 cm cells, far beyond any workspace.
  const auto bits = [](int v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(v) + (1 << 20)) & 0x1FFFFF;
  };
  return bits(cell.x()) | bits(cell.y()) << 21 | bits(cell.z()) << 42;
}

CollisionChecker::CollisionChecker(const RobotModel& robot, const OccupancyMap& map, double padding_m,
                                   bool check_end_effector, const OccupancyMap* whole_arm_map)
    : robot_(robot),
      map_(map),
      padding_m_(padding_m),
      check_end_effector_(check_end_effector),
      whole_arm_map_(whole_arm_map) {}

namespace {
/// Calls `f(capsule index, capsule, voxel centre, clearance, voxel radius)` for every voxel whose
/// circumscribed sphere comes within `up_to_m` of a checked capsule at q (clearance: capsule
/// surface to the voxel's centre, m), capsule by capsule; stops as soon as `f` returns true.
/// Every capsule is checked against `whole_arm_map` when there is one; against `map`, the links
/// are, and the hand when check_end_effector.
template <typename F>
void for_each_voxel_near(const RobotModel& robot, const OccupancyMap& map, bool check_end_effector,
                         const OccupancyMap* whole_arm_map, const Eigen::VectorXd& q, double up_to_m, F&& f) {
  const std::vector<PlacedCapsule> placed = robot.placed_capsules(q);
  for (std::size_t i = 0; i < placed.size(); ++i) {
    const PlacedCapsule& c = placed[i];
    for (const OccupancyMap* against : {&map, whole_arm_map}) {
      if (against == nullptr || (against == &map && !check_end_effector && robot.capsules()[i].end_effector)) continue;
      // A voxel is occupied somewhere inside: its circumscribed sphere covers it.
      const double voxel_radius = 0.5 * std::sqrt(3.0) * against->voxel_m();
      const double reach = c.radius_m + up_to_m + voxel_radius;
      const Eigen::Vector3d lo = c.a_B.cwiseMin(c.b_B).array() - reach, hi = c.a_B.cwiseMax(c.b_B).array() + reach;
      const bool stop = against->any_near(lo, hi, [&](const Eigen::Vector3d& v) {
        const double d = distance_to_segment(v, c.a_B, c.b_B);
        return d <= reach && f(i, c, v, d - c.radius_m, voxel_radius);
      });
      if (stop) return;
    }
  }
}
}  // namespace

std::optional<Contact> CollisionChecker::first_contact(const Eigen::VectorXd& q) const {
  ++checks_;
  std::optional<Contact> hit;
  for_each_voxel_near(robot_, map_, check_end_effector_, whole_arm_map_, q, padding_m_,
                      [&](std::size_t i, const PlacedCapsule&, const Eigen::Vector3d& v, double clearance_m, double) {
                        hit = Contact{robot_.capsules()[i].link, v, clearance_m};
                        return true;
                      });
  return hit;
}

std::optional<double> CollisionChecker::clearance(const Eigen::VectorXd& q, double up_to_m) const {
  ++checks_;
  std::optional<double> nearest;
  for_each_voxel_near(
      robot_, map_, check_end_effector_, whole_arm_map_, q, up_to_m,
      [&](std::size_t, const PlacedCapsule&, const Eigen::Vector3d&, double to_centre_m, double voxel_radius) {
        const double c = to_centre_m - voxel_radius;
        nearest = std::min(nearest.value_or(c), c);
        return false;  // every voxel near: the nearest, not the first
      });
  return nearest;
}

std::optional<double> padding_to_goal(const CollisionChecker& checker, const Eigen::VectorXd& q_goal, double padding_m,
                                      double min_padding_m, double margin_m) {
  if (!(min_padding_m >= 0.0 && min_padding_m <= padding_m && margin_m >= 0.0)) {
    throw WaypointsError("padding_to_goal: expected 0 <= min_padding_m (" + std::to_string(min_padding_m) +
                         ") <= padding_m (" + std::to_string(padding_m) + ") and margin_m (" +
                         std::to_string(margin_m) + ") >= 0");
  }
  const std::optional<double> c = checker.clearance(q_goal, padding_m);
  if (!c) return padding_m;
  if (*c - margin_m < min_padding_m) return std::nullopt;
  return *c - margin_m;
}

std::optional<FlooredChunk> floored_chunk(const RobotModel& robot, const CollisionChecker& checker,
                                          const Eigen::VectorXd& q_start, const ActionChunk& chunk, double padding_m,
                                          double min_padding_m, double margin_m, const ChunkFloor& floor) {
  if (chunk.waypoints.empty()) throw WaypointsError("floored_chunk: the chunk has no waypoints");
  if (!(floor.step_m > 0.0 && floor.step_m <= floor.max_raise_m && std::isfinite(floor.max_raise_m))) {
    throw WaypointsError("floored_chunk: expected 0 < step_m (" + std::to_string(floor.step_m) + ") <= max_raise_m (" +
                         std::to_string(floor.max_raise_m) + ")");
  }
  const double z_end_m = chunk.waypoints.back().X_BE.translation().z();
  // The count of steps, not a sum of them: no rounding leaves out the last.
  const int steps = static_cast<int>(std::floor(floor.max_raise_m / floor.step_m + 1e-9));
  // The waypoints before the first one a floor moves are the given chunk's, and so is their
  // chained IK: only the rest is solved again. A higher floor moves no fewer, so the IK of the
  // first floor's unmoved waypoints serves every floor after it.
  std::vector<Eigen::VectorXd> unmoved;
  for (int k = 1; k <= steps; ++k) {
    FlooredChunk out{chunk, {}, k * floor.step_m, 0.0};
    std::size_t first_moved = chunk.waypoints.size();
    for (std::size_t i = 0; i < out.chunk.waypoints.size(); ++i) {
      double& z = out.chunk.waypoints[i].X_BE.translation().z();
      if (z < z_end_m + out.raise_m) {
        z = z_end_m + out.raise_m;
        first_moved = std::min(first_moved, i);
      }
    }
    ActionChunk part = out.chunk;
    if (k == 1) {
      part.waypoints.resize(first_moved);
      unmoved = chained_ik(robot, q_start, part);
    }
    out.joint_targets.assign(unmoved.begin(), unmoved.begin() + static_cast<std::ptrdiff_t>(first_moved));
    part.waypoints.assign(out.chunk.waypoints.begin() + static_cast<std::ptrdiff_t>(first_moved),
                          out.chunk.waypoints.end());
    for (Eigen::VectorXd& q : chained_ik(robot, first_moved == 0 ? q_start : unmoved[first_moved - 1], part)) {
      out.joint_targets.push_back(std::move(q));
    }
    if (const auto p = padding_to_goal(checker, out.joint_targets.back(), padding_m, min_padding_m, margin_m)) {
      out.padding_m = *p;
      return out;
    }
  }
  return std::nullopt;
}

std::string Contact::to_string() const {
  char s[160];
  std::snprintf(s, sizeof s, " %.1f cm from the voxel at (%.3f, %.3f, %.3f) m", 100.0 * clearance_m, p_B.x(), p_B.y(),
                p_B.z());
  return "link '" + link + "'" + s;
}

bool CollisionChecker::segment_collides(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, double step_rad) const {
  const int steps = std::max(1, static_cast<int>(std::ceil((q1 - q0).cwiseAbs().maxCoeff() / step_rad)));
  for (int i = 0; i <= steps; ++i) {
    if (collides(q0 + (q1 - q0) * (static_cast<double>(i) / steps))) return true;
  }
  return false;
}

std::optional<std::size_t> CollisionChecker::path_collides(const Eigen::VectorXd& q_start,
                                                           const std::vector<Eigen::VectorXd>& path,
                                                           double step_rad) const {
  const Eigen::VectorXd* from = &q_start;
  for (std::size_t i = 0; i < path.size(); ++i) {
    if (segment_collides(*from, path[i], step_rad)) return i;
    from = &path[i];
  }
  return std::nullopt;
}

namespace {
/// OMPL's console messages, into the workspace log at debug level. Its "errors" here are
/// expected outcomes (a goal the validity checker rejects, no path in the budget), each already
/// a ReachStatus with its message; printed to stderr they read as failures of an evaluation
/// that went as it should. `cavla --log-level debug` shows them.
class OmplToLog : public ompl::msg::OutputHandler {
 public:
  void log(const std::string& text, ompl::msg::LogLevel level, const char* filename, int line) override {
    static const char* const kLevels[] = {"debug", "info", "warning", "error"};
    const char* name = level >= ompl::msg::LOG_DEBUG && level <= ompl::msg::LOG_ERROR ? kLevels[level] : "dev";
    logger()->debug("OMPL {}: {} ({}:{})", name, text, filename, line);
  }
};
}  // namespace

struct Reacher::Impl {
  RobotModel robot;
  WaypointSmoother smoother;
};

Reacher::Reacher(RobotModel robot, std::uint64_t seed) {
  static const bool seeded = [seed] {
    ompl::RNG::setSeed(seed);
    static OmplToLog to_log;
    ompl::msg::useOutputHandler(&to_log);
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    return true;
  }();
  (void)seeded;
  WaypointSmoother smoother(robot);
  impl_ = std::make_unique<Impl>(Impl{std::move(robot), std::move(smoother)});
}
Reacher::~Reacher() = default;
const RobotModel& Reacher::robot() const { return impl_->robot; }

ReachResult Reacher::reach(const ReachRequest& req, const OccupancyMap& map) const {
  const auto t0 = std::chrono::steady_clock::now();
  const RobotModel& robot = impl_->robot;
  const Limits& L = robot.limits();
  const int n = robot.num_joints();
  if (!(req.planning_budget_s > 0.0) || !std::isfinite(req.planning_budget_s)) {
    throw WaypointsError("reach: planning_budget_s = " + std::to_string(req.planning_budget_s) + ": expected > 0");
  }
  if (req.q_start.size() != n || !req.q_start.allFinite()) {
    throw WaypointsError("reach: q_start must have " + std::to_string(n) + " finite entries");
  }
  if (req.random_ik_starts < 0) {
    throw WaypointsError("reach: random_ik_starts = " + std::to_string(req.random_ik_starts) + ": expected >= 0");
  }
  if (!(req.max_joint_speed_fraction > 0.0 && req.max_joint_speed_fraction <= 1.0)) {
    throw WaypointsError("reach: max_joint_speed_fraction must be in (0, 1]");
  }
  ReachResult out;
  // Past a limit (the validator's test), no trajectory from the start can be valid.
  for (int j = 0; j < n; ++j) {
    if (const auto limit = position_limit_passed(L, j, req.q_start(j))) {
      std::ostringstream m;
      m << "the start configuration is past a joint limit: joint " << j + 1 << " at " << req.q_start(j)
        << " rad, limit " << *limit << " rad";
      out.status = ReachStatus::kStartOutOfLimits;
      out.message = m.str();
      return out;
    }
  }
  const OccupancyMap* whole_arm = req.whole_arm_obstacles ? &*req.whole_arm_obstacles : nullptr;
  const CollisionChecker checker(robot, map, req.padding_m, req.check_end_effector, whole_arm);
  // Planning keeps extra clearance: the smoothing spline rounds the path's corners, and the
  // smoothed trajectory is checked with the requested padding afterwards.
  const CollisionChecker planning_checker(robot, map, req.padding_m + kPlanningMargin_m, req.check_end_effector,
                                          whole_arm);
  if (const auto contact = checker.first_contact(req.q_start)) {
    out.status = ReachStatus::kStartInCollision;
    out.message = "the start configuration is within padding of an obstacle: " + contact->to_string();
    return out;
  }
  // Goal: the given configuration, or IK from the start, trying more seeds for a free one.
  if (req.q_goal) {
    if (req.q_goal->size() != n || !req.q_goal->allFinite()) throw WaypointsError("reach: q_goal has the wrong size");
    out.q_goal = *req.q_goal;
  } else {
    bool found = false, reachable = false;
    for (std::uint64_t s = 0; s < 6 && !found; ++s) {
      IkOptions ik;
      ik.seed = s;
      const IkResult r = robot.inverse_kinematics(req.X_BE_goal, s == 0 ? req.q_start : robot.rest_posture(), ik);
      if (r.status != IkStatus::kSolved) continue;
      reachable = true;
      out.q_goal = r.q;
      found = !checker.collides(r.q);
    }
    // Random starts land elsewhere on the self-motion; of the free solutions, the one nearest
    // the start makes the shortest way. Free with the planner's margin too: the way there
    // likely needs planning (the first solutions' way is blocked), and the planner would find
    // a goal within its margin invalid.
    std::mt19937_64 rng(1);
    double nearest = std::numeric_limits<double>::infinity();
    int near_limit = 0, blocked = 0;  // random-start solutions passed over, and why
    for (int s = 0; s < req.random_ik_starts && !found; ++s) {
      Eigen::VectorXd from(n);
      for (int j = 0; j < n; ++j) {
        from(j) = std::uniform_real_distribution<double>(L.position_min_rad(j), L.position_max_rad(j))(rng);
      }
      IkOptions ik;
      ik.restarts = 0;
      const IkResult r = robot.inverse_kinematics(req.X_BE_goal, from, ik);
      if (r.status != IkStatus::kSolved) continue;
      reachable = true;
      // IK clamps to the limits: a solution on one leaves the controller no room (its tracking
      // overshoots past the limit, and every later trajectory from there is refused).
      const bool inside = (r.q - L.position_min_rad).minCoeff() >= kIkLimitMarginRad &&
                          (L.position_max_rad - r.q).minCoeff() >= kIkLimitMarginRad;
      const double d = (r.q - req.q_start).cwiseAbs().maxCoeff();
      if (!inside) {
        ++near_limit;
      } else if (d < nearest) {  // (the counts matter only while none is found)
        if (planning_checker.collides(r.q)) {
          ++blocked;
        } else {
          nearest = d, out.q_goal = r.q;
        }
      }
    }
    found = found || std::isfinite(nearest);
    if (!reachable) {
      out.status = ReachStatus::kGoalUnreachable;
      out.message = "IK found no configuration for the goal pose";
      return out;
    }
    if (out.q_goal.size() != n) {
      // Only random starts solved the pose, and none of their solutions is usable: there is no
      // goal configuration to check or plan to (an evaluation episode once threw here).
      std::ostringstream m;
      m << "IK solved the goal pose only from random starts, and of those solutions " << near_limit << " lie within "
        << kIkLimitMarginRad << " rad of a joint limit and " << blocked
        << " within padding plus the planner's margin of an obstacle";
      out.status = blocked > 0 ? ReachStatus::kGoalInCollision : ReachStatus::kGoalUnreachable;
      out.message = m.str();
      return out;
    }
  }
  if (const auto contact = checker.first_contact(out.q_goal)) {
    out.status = ReachStatus::kGoalInCollision;
    out.message = "every goal configuration found is within padding of an obstacle: " + contact->to_string();
    return out;
  }

  if (!checker.segment_collides(req.q_start, out.q_goal)) {
    out.status = ReachStatus::kDirect;
    out.path = {req.q_start, out.q_goal};
  } else {
    auto space = std::make_shared<ob::RealVectorStateSpace>(static_cast<unsigned>(n));
    ob::RealVectorBounds bounds(static_cast<unsigned>(n));
    for (int j = 0; j < n; ++j) {
      bounds.setLow(static_cast<unsigned>(j), L.position_min_rad(j));
      bounds.setHigh(static_cast<unsigned>(j), L.position_max_rad(j));
    }
    space->setBounds(bounds);
    og::SimpleSetup setup(space);
    setup.setStateValidityChecker([&](const ob::State* s) {
      const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
      return !planning_checker.collides(Eigen::Map<const Eigen::VectorXd>(v->values, n));
    });
    // Motions are checked every ~0.01 rad (the resolution is a fraction of the space's extent).
    setup.getSpaceInformation()->setStateValidityCheckingResolution(0.01 / space->getMaximumExtent());
    const auto si = setup.getSpaceInformation();
    ob::PlannerPtr planner;
    if (req.planner == "RRTConnect")
      planner = std::make_shared<og::RRTConnect>(si);
    else if (req.planner == "RRT")
      planner = std::make_shared<og::RRT>(si);
    else if (req.planner == "BiTRRT")
      planner = std::make_shared<og::BiTRRT>(si);
    else if (req.planner == "PRM")
      planner = std::make_shared<og::PRM>(si);
    else if (req.planner == "KPIECE1")
      planner = std::make_shared<og::KPIECE1>(si);
    else
      throw WaypointsError("reach: unknown planner '" + req.planner + "' (RRTConnect, RRT, BiTRRT, PRM, KPIECE1)");
    setup.setPlanner(planner);
    ob::ScopedState<> start(space), goal(space);
    for (int j = 0; j < n; ++j) {
      start[static_cast<unsigned>(j)] = req.q_start(j);
      goal[static_cast<unsigned>(j)] = out.q_goal(j);
    }
    setup.setStartAndGoalStates(start, goal);
    const auto t_plan = std::chrono::steady_clock::now();
    const ob::PlannerStatus status = setup.solve(req.planning_budget_s);
    if (status != ob::PlannerStatus::EXACT_SOLUTION) {
      out.plan_time_ms = elapsed_ms(t_plan);
      out.status = ReachStatus::kTimeout;
      out.message = std::string("OMPL ") + req.planner + ": " + status.asString();
      out.total_time_ms = elapsed_ms(t0);
      return out;
    }
    setup.simplifySolution();  // one shortcut-and-smooth pass; more is the Ipopt smoother's job
    out.plan_time_ms = elapsed_ms(t_plan);
    for (const ob::State* s : setup.getSolutionPath().getStates()) {
      const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
      out.path.emplace_back(Eigen::Map<const Eigen::VectorXd>(v->values, n));
    }
    out.status = ReachStatus::kPlanned;
  }

  // Time the path: waypoints one policy period apart, no joint faster than the fraction of its
  // limit; then smooth with the path's configurations as joint targets, at rest at both ends.
  const double period_s = 0.05;
  SmoothingRequest smooth;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  smooth.current = SmoothingRequest::joint_state(req.q_start, zero, zero);
  smooth.options.final_chunk = true;
  smooth.chunk.period_s = period_s;
  int k = 0;
  for (size_t i = 1; i < out.path.size(); ++i) {
    const Eigen::VectorXd dq = out.path[i] - out.path[i - 1];
    const double per_step =
        (dq.cwiseAbs().array() / (req.max_joint_speed_fraction * L.velocity_rad_s.array() * period_s)).maxCoeff();
    const int steps = std::max(2, static_cast<int>(std::ceil(per_step)));
    for (int s = 1; s <= steps; ++s) {
      const Eigen::VectorXd q = out.path[i - 1] + dq * (static_cast<double>(s) / steps);
      Waypoint w;
      w.time_from_start_s = period_s * ++k;
      w.X_BE = robot.forward_kinematics(q);
      smooth.chunk.waypoints.push_back(w);
      smooth.joint_targets.push_back(q);
    }
  }
  const SmoothingResult smoothed = impl_->smoother.smooth(smooth);
  if (!smoothed.ok()) {
    out.status = ReachStatus::kSmoothingFailed;
    out.message = std::string("smoothing the path: ") + to_string(smoothed.status) + ": " + smoothed.message;
    out.total_time_ms = elapsed_ms(t0);
    return out;
  }
  // The spline rounds the path's corners: check every millisecond sample again, with padding.
  for (const TrajectorySample& s : smoothed.trajectory.samples) {
    if (checker.collides(s.q)) {
      out.status = ReachStatus::kSmoothingFailed;
      out.message = "the smoothed trajectory collides at t = " + std::to_string(s.t_s) + " s";
      out.total_time_ms = elapsed_ms(t0);
      return out;
    }
  }
  out.collision_free = true;
  out.trajectory = smoothed.trajectory;
  out.total_time_ms = elapsed_ms(t0);
  return out;
}

}  // namespace cavla

namespace cavla {
namespace {

void sample_box_surface(const Eigen::Vector3d& c, const Eigen::Vector3d& h, double step,
                        std::vector<Eigen::Vector3d>& out) {
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (double side : {-1.0, 1.0}) {
      for (double a = -h(u); a <= h(u) + 1e-9; a += step) {
        for (double b = -h(v); b <= h(v) + 1e-9; b += step) {
          Eigen::Vector3d p = c;
          p(axis) += side * h(axis);
          p(u) += a;
          p(v) += b;
          out.push_back(p);
        }
      }
    }
  }
}

}  // namespace

TabletopScene TabletopScene::random(const RobotModel& robot, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  TabletopScene scene;
  const Eigen::Matrix3d R_down = robot.forward_kinematics(robot.rest_posture()).linear();
  const double x = 0.45 + 0.1 * u(rng);
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity(), goal = start;
  start.linear() = goal.linear() = R_down;
  start.translation() = Eigen::Vector3d(x, -0.25 - 0.05 * u(rng), 0.12 + 0.06 * u(rng));
  goal.translation() = Eigen::Vector3d(x + 0.1 * (u(rng) - 0.5), 0.25 + 0.05 * u(rng), 0.12 + 0.06 * u(rng));
  scene.X_BE_goal = goal;
  // The wall between them, and loose boxes away from both poses.
  const double height = 0.22 + 0.12 * u(rng);
  scene.boxes.push_back({Eigen::Vector3d(x + 0.05 * (u(rng) - 0.5), 0.0, 0.5 * height),
                         Eigen::Vector3d(0.08 + 0.06 * u(rng), 0.02 + 0.02 * u(rng), 0.5 * height)});
  for (int i = 0; i < 2; ++i) {
    const Eigen::Vector3d half(0.02 + 0.03 * u(rng), 0.02 + 0.03 * u(rng), 0.03 + 0.05 * u(rng));
    const Eigen::Vector3d centre(0.3 + 0.5 * u(rng), (i == 0 ? -1.0 : 1.0) * (0.08 + 0.07 * u(rng)), half.z());
    scene.boxes.push_back({centre, half});
  }
  const double step = 0.015;
  for (double px = 0.2; px <= 0.9; px += 0.02) {
    for (double py = -0.55; py <= 0.55; py += 0.02) scene.cloud_B.emplace_back(px, py, 0.0);
  }
  for (const auto& [c, h] : scene.boxes) sample_box_surface(c, h, step, scene.cloud_B);
  const IkResult ik = robot.inverse_kinematics(start, robot.rest_posture());
  scene.q_start = ik.q;
  return scene;
}

}  // namespace cavla
