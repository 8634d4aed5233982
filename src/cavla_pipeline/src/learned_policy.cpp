#include "learned_policy.hpp"

#include <algorithm>
#include <cctype>

#include <cavla_common/logging.hpp>
#include <cavla_depth/point_cloud.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cavla_roi/entities.hpp>
#include <cavla_roi/tracker.hpp>
#include <cavla_sim/simulation.hpp>
#include <cavla_waypoints/reach.hpp>
#include <cavla_waypoints/smoother.hpp>
#include <cavla_waypoints/validator.hpp>
#include <chrono>
#include <cmath>
#include <future>

#include "task_roi.hpp"

namespace cavla::cli {

namespace {

/// How far the arm may be from the running trajectory for the next to start from that
/// trajectory (rad, any joint): beyond, the measured state is the start.
constexpr double kHandoffToleranceRad = 0.02;
/// What the loop's smoothing accepts as meeting a waypoint (m, rad).
constexpr double kLoopWaypointErrorM = 0.05;
constexpr double kLoopWaypointErrorRad = 0.35;
/// The largest slow-down of a chunk the loop accepts (the smoother's default is 4).
constexpr double kLoopMaxTimeScale = 20.0;
/// Trajectories stay this far inside the joint position limits (rad): a chunk that presses a
/// joint against its limit (IK saturates there) was tracked up to 7 mrad past it, and every
/// trajectory from there failed validation at t = 0 until the arm drifted back.
constexpr double kLoopPositionMarginRad = 0.01;
/// The chunk's TCP targets are moved this far inside the robot's workspace box (m) before IK:
/// a trajectory through a target past the box fails validation and the arm holds, where the
/// next chunk may ask the same. (One demo.sh run had 159 of 2,447 steps refused for the box's
/// floor; whether targets or the arm's own state were past it is not known, see ARCHITECTURE.)
/// The margin covers the spline's sag between targets.
constexpr double kWorkspaceMarginM = 0.005;
/// Smoothing's share of a step (s) at most, whatever the period leaves: past it the running
/// trajectory goes on, or the arm holds.
constexpr double kLoopSmoothingBudgetS = 0.025;
/// What a step spends after smoothing's deadline: Ipopt's overshoot of it (one iteration, p99
/// 2.9 ms over DDS in demo.sh), validation and publishing (p99 1 ms), with a margin for the
/// scheduler of two busy cores (s). Taking the frames in is counted, from the caller's start.
constexpr double kLoopOutsideSmoothingS = 0.008;
/// Smoothing is never given less than this (s); it then times out, and the running trajectory
/// goes on or the chunk's joint targets are followed.
constexpr double kLoopMinSmoothingBudgetS = 0.005;

/// Execution::kEnsembled: a chunk planned this long ago weighs exp(-decay * age) against the
/// new one's 1 (1/s). 0: every chunk that covers an instant alike, as ACT's near-uniform weights.
constexpr double kEnsembleDecayPerS = 0.0;

/// Obstacles: the static camera's points more than this above the base frame's z = 0, the
/// table top the arm is mounted on (m). The table itself is the workspace floor's business.
constexpr double kSupportSurfaceM = 0.015;
/// Voxel edge of the obstacle map and the clearance the arm keeps from it (m; the refusal's
/// message gives the clearance). 1 cm voxels as the expert's (cavla_sim's expert.cpp): a voxel counts as
/// its circumscribed sphere, so 2 cm voxels asked for up to 1.7 cm more clearance than the
/// demos keep, and refused the goals the policy learnt from them ("goal_in_collision").
constexpr double kObstacleVoxelM = 0.01;
constexpr double kObstaclePaddingM = 0.01;
/// Where the chunk's end comes closer than kObstaclePaddingM (padding_to_goal), the way to it
/// keeps that end's clearance less the margin, and no less than the least (m). 1 mm, not 4: on
/// dev seed 2001, at the expert's own grasp height of a soup container beside a taller
/// neighbour, panda_link7 came 2 mm from the sphere of a voxel on the neighbour's top; with 4 mm
/// only a floor at the container's top let the chunk through.
constexpr double kMinObstaclePaddingM = 0.001;
constexpr double kGoalClearanceMarginM = 0.002;
/// Beside a taller neighbour the policy asks for a grasp that brings an arm link (the elbow,
/// the wrist) closer to the neighbour than kMinObstaclePaddingM allows, and asks for it again
/// at every step from the held arm: a deadlock, whatever the least padding (lowered to 1 mm
/// without a floor, the policy asked for 0.3 mm). The chunk then gets a floor: no TCP target
/// below its end's height raised by the least multiple of this step (m) that gives the end that
/// clearance ...
constexpr double kFloorStepM = 0.005;
/// ... up to this (m): higher, the fingers would close above the grasp of every object of the
/// bench (the expert's is 2.8 cm below a tall one's top), and each floor tried costs the
/// chunk's IK again.
constexpr double kMaxFloorRaiseM = 0.03;
/// The straight way to the chunk is checked every this much joint motion (rad).
constexpr double kBlockedCheckStepRad = 0.02;
/// Below this joint speed (rad/s, every joint) the arm counts as at rest: a reach starts at rest.
constexpr double kAtRestRadS = 0.05;
/// OMPL's planning time when the way is blocked (s), twice when the goal is in collision. It
/// runs on a worker thread while the steps hold the arm at rest, so no step waits for it.
constexpr double kReachBudgetS = 0.2;
/// When the chunk's last IK target is in collision, IK of its pose from this many random
/// configurations too (a few ms at rest, where the arm holds anyway).
constexpr int kRandomIkStarts = 12;
/// Why the loop plans a reach with OMPL: its log lines and refusals begin with reach_text.
enum class ReachWhy {
  kBlocked,         ///< the straight way to the chunk passes an obstacle
  kBetweenMotions,  ///< back to the rest posture between a compound's motions
};
const char* reach_text(ReachWhy why) { return why == ReachWhy::kBlocked ? "blocked" : "between motions"; }

/// The gripper follows the chunk's waypoint this many steps ahead (index 2: 150 ms at 20 Hz),
/// not its first: the network learns the close and the release as "a few steps from now"
/// within each chunk, and in the closed loop a policy that stops just short of where it would
/// close keeps predicting the close a few steps ahead, never at the first waypoint.
constexpr std::size_t kGripperLookahead = 2;

/// A compound's motion is done once its object lies released in its place: the tracked positions
/// within this of each other along x and y (m; the bench's areas are 14 cm wide) ...
constexpr double kPlacedToleranceM = 0.06;
/// ... with the gripper commanded open and its fingers at least this fraction of their full
/// opening apart (the arm must not leave while they still touch the object) ...
constexpr double kReleasedOpening = 0.9;
/// ... for this many steps in a row (0.25 s at 20 Hz: the object has settled).
constexpr int kPlacedSteps = 5;

std::string lower_case(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

double gripper_command(const ActionChunk& chunk) {
  return chunk.waypoints.at(std::min(kGripperLookahead, chunk.waypoints.size() - 1)).gripper;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Which of a mask's pixels masked_points keeps.
enum class Keep { kOutside, kInside };

/// The static camera's points outside (or inside) `mask` of `depth_m`, above the table (base frame, m).
std::vector<Eigen::Vector3d> masked_points(BackProjector& projector, const Image<float>& depth_m,
                                           const CameraModel& camera, const Mask& mask, Keep keep) {
  Image<float> depth = depth_m;
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    if ((mask.data[i] != 0) == (keep == Keep::kOutside)) depth.data[i] = 0.0f;  // 0 = no return: dropped
  }
  const PointCloud cloud = projector.backproject(depth, camera, CloudFrame::kBase);
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<std::size_t>(cloud.xyz.cols()));
  for (Eigen::Index i = 0; i < cloud.xyz.cols(); ++i) {
    if (cloud.xyz(2, i) > kSupportSurfaceM) points.push_back(cloud.xyz.col(i).cast<double>());
  }
  return points;
}

/// `points` as voxels, off the arm's own links at q.
OccupancyMap points_map(const std::vector<Eigen::Vector3d>& points, const RobotModel& robot, const Eigen::VectorXd& q,
                        const char* what) {
  OccupancyStats stats;
  OccupancyMap map = OccupancyMap::from_points(points, kObstacleVoxelM, &robot, &q, &stats);
  logger()->debug("{}: {} points above the table, {} on the arm, {} voxels", what, points.size(), stats.robot_excluded,
                  stats.occupied_voxels);
  return map;
}

/// What the static camera sees that the task does not name: its points outside the ROI (the
/// task's entities and the gripper, dilated). The loop checks the arm's links against it, not
/// the hand: the hand goes where the policy sends it, next to what it grasps, and a mask's edge
/// left there would block every grasp.
OccupancyMap obstacle_map(BackProjector& projector, const RgbdFrame& frame, const CameraModel& camera, const Mask& roi,
                          const RobotModel& robot, const Eigen::VectorXd& q) {
  return points_map(masked_points(projector, frame.depth, camera, roi, Keep::kOutside), robot, q, "obstacles");
}

/// What the whole arm, the hand included, keeps clear of: a compound's objects outside its
/// current motion (TaskRoi::Step::aside), each seen point with a column under it down to the
/// table. The camera sees an object's top and its near side; the arm comes at it from the
/// robot's side, which the camera does not see. `depth_m`: the frame's, or Step::aside_depth_m.
OccupancyMap set_aside_map(BackProjector& projector, const Image<float>& depth_m, const CameraModel& camera,
                           const Mask& aside, const RobotModel& robot, const Eigen::VectorXd& q) {
  std::vector<Eigen::Vector3d> points = masked_points(projector, depth_m, camera, aside, Keep::kInside);
  const std::size_t seen = points.size();
  for (std::size_t i = 0; i < seen; ++i) {
    for (double z = points[i].z() - kObstacleVoxelM; z > kSupportSurfaceM; z -= kObstacleVoxelM) {
      points.emplace_back(points[i].x(), points[i].y(), z);
    }
  }
  return points_map(points, robot, q, "objects set aside");
}

}  // namespace

struct PolicyStep::Impl {
  Impl(const RobotModel& r, const std::string& checkpoint, const std::string& catalog, const std::string& lexicon,
       double period, Execution execution)
      : period_s(period),
        robot(r),
        policy(CavlaPolicy::load(checkpoint)),
        catalog(AppearanceCatalog::load(catalog)),
        extractor(Lexicon::load(lexicon)),
        smoother(r),
        reacher(r) {
    if (!(period_s > 0.0) || !std::isfinite(period_s)) {
      throw InvalidArgument("PolicyStep: period_s = " + std::to_string(period_s) + ": expected > 0 (s)");
    }
    if (execution == Execution::kEnsembled) ensemble.emplace(kEnsembleDecayPerS);
  }
  /// The loop's period (s): a step's whole budget, frames in to trajectory published.
  double period_s;
  const RobotModel& robot;
  CavlaPolicy policy;
  AppearanceCatalog catalog;
  EntityExtractor extractor;
  Decomposer narrator;
  WaypointSmoother smoother;
  Reacher reacher;
  BackProjector projector;
  TaskContext task;  ///< what the policy reads: the current subtask's
  std::unique_ptr<TaskRoi> roi;
  /// A compound runs one motion at a time (Narrative::subtasks): the policy reads the current
  /// one's steps, ROI and entities (its object, then its place), as it was trained on single
  /// motions; the next starts once that object lies released in its place. Entities are
  /// indices into roi->names(); a single motion has one subtask of every entity.
  std::vector<Narrative> subtasks;
  std::vector<std::vector<std::size_t>> subtask_entities;
  std::size_t subtask = 0;
  int placed_steps = 0;                                     ///< in a row, of the current motion
  bool gripper_closed = false;                              ///< the last chunk's command
  std::vector<std::optional<Eigen::Vector3f>> positions_B;  ///< of roi->names(), this step
  // The trajectory sent last and the state stamp it started from: the next one starts from its
  // state at the next stamp, so that overlapping chunks join with continuous velocity and
  // acceleration (and Ipopt starts warm).
  std::optional<SmoothingResult> last;
  double last_stamp_s = 0.0;
  /// While a reach around an obstacle runs (until this stamp), the policy's chunks wait.
  std::optional<double> reaching_until_s;
  /// Execution::kEnsembled: the recent chunks each new one is blended with.
  std::optional<ChunkEnsemble> ensemble;
  /// A reach OMPL plans on a worker thread from the arm at rest, up to 2 x kReachBudgetS, eight
  /// periods: the steps go on at the loop's rate meanwhile, holding the arm (so the
  /// controller's watchdog sees the loop alive), and send the reach once it is planned.
  struct PendingReach {
    std::future<ReachResult> result;  ///< its destructor waits for the worker
    Eigen::VectorXd q_start;          ///< rad, where the arm rests
    ReachWhy why;
    std::size_t subtask;  ///< the motion it was planned for
    std::chrono::steady_clock::time_point started;
  };
  std::optional<PendingReach> pending_reach;
  /// The open hand standing still while its chunks go out: told once, at info level, with where.
  StallWatch stall;
  /// The arm stops following the chunks (a hold, a refusal, a reach): start both afresh.
  void restart() {
    last.reset();
    if (ensemble) ensemble->clear();
  }

  /// Starts OMPL planning from the arm at rest to `q_goal` around the map's obstacles
  /// (pending_reach) and holds, refusing with `holding`; reach_result sends the reach once it is
  /// planned. Moving, it holds without planning (OMPL's trajectory starts at rest). `why`'s
  /// reach_text begins the log lines and the other refusals.
  /// `X_BE_goal`, when given, is q_goal's pose: a q_goal in collision is then replaced by
  /// another IK solution of it that is free, if the reacher finds one. The arm's links keep
  /// `padding_m` from the map's voxels, and the whole arm from `whole_arm_map`'s when given.
  StepCommand reach_around(StepCommand out, const PolicyInput& in, const Eigen::VectorXd& q_goal,
                           const OccupancyMap& map, const OccupancyMap* whole_arm_map, double padding_m, ReachWhy why,
                           const std::string& holding,
                           const std::optional<Eigen::Isometry3d>& X_BE_goal = std::nullopt);
  /// The reacher's answer, on the worker thread.
  ReachResult plan_reach(ReachRequest request, const OccupancyMap& map,
                         const std::optional<Eigen::Isometry3d>& X_BE_goal) const;
  /// A step while pending_reach plans: holds until the plan is in, then sends the reach (the
  /// policy's chunks wait until its last period) or refuses with its status.
  StepCommand reach_result(StepCommand out, const PolicyInput& in);
  /// After a compound's motion: back to the rest posture, where the demos start, before the
  /// next (from just above what it released, the policy would grasp that again).
  bool return_to_rest = false;
  void begin_subtask(std::size_t i);
  /// This step's check of the current motion's object in its place (counts placed_steps).
  bool motion_done(const RobotState& state);
};

void PolicyStep::Impl::begin_subtask(std::size_t i) {
  if (ensemble) ensemble->clear();  // the last motion's chunks say nothing of this one
  stall.reset();
  subtask = i;
  placed_steps = 0;
  return_to_rest = i > 0;
  task = TaskContext{task.instruction, subtasks[i], std::nullopt, {}};
  std::vector<std::string> focus;
  if (subtasks.size() > 1) {
    for (std::size_t k : subtask_entities[i]) focus.push_back(roi->names()[k]);
    logger()->info("subtask {} of {}: {}", i + 1, subtasks.size(), subtasks[i].text());
  }
  roi->set_focus(std::move(focus));
  policy.set_task(task);
}

bool PolicyStep::Impl::motion_done(const RobotState& state) {
  const std::vector<std::size_t>& ids = subtask_entities[subtask];
  if (ids.size() < 2 || positions_B.size() != roi->names().size()) return false;
  const auto& p_object = positions_B[ids.front()];
  const auto& p_place = positions_B[ids.back()];
  const bool placed = !gripper_closed && state.gripper_width_m >= kReleasedOpening * robot.gripper_max_width_m() &&
                      p_object && p_place &&
                      (p_object->head<2>() - p_place->head<2>()).cwiseAbs().maxCoeff() < kPlacedToleranceM;
  placed_steps = placed ? placed_steps + 1 : 0;
  return placed_steps >= kPlacedSteps;
}

StepCommand PolicyStep::Impl::reach_around(StepCommand out, const PolicyInput& in, const Eigen::VectorXd& q_goal,
                                           const OccupancyMap& map, const OccupancyMap* whole_arm_map, double padding_m,
                                           ReachWhy why_code, const std::string& holding,
                                           const std::optional<Eigen::Isometry3d>& X_BE_goal) {
  restart();
  const std::string why = reach_text(why_code);
  const bool at_rest = in.robot.dq.size() != in.robot.q.size() || in.robot.dq.cwiseAbs().maxCoeff() < kAtRestRadS;
  if (!at_rest) {
    logger()->debug("{} at t = {:.2f} s while moving: holding", why, in.robot.stamp_s);
    // OMPL's trajectory starts at rest: hold now (the controller stops the arm), plan next step.
    out.refusal = why + ": " + holding;
    return out;
  }
  ReachRequest request;
  request.q_start = in.robot.q;
  request.q_goal = q_goal;
  request.planning_budget_s = kReachBudgetS;
  request.padding_m = padding_m;
  request.check_end_effector = false;
  if (whole_arm_map) request.whole_arm_obstacles = *whole_arm_map;
  logger()->debug("{} at t = {:.2f} s: planning a reach on the worker thread, holding", why, in.robot.stamp_s);
  pending_reach = PendingReach{
      std::async(std::launch::async, [this, request, map, X_BE_goal] { return plan_reach(request, map, X_BE_goal); }),
      in.robot.q, why_code, subtask, std::chrono::steady_clock::now()};
  out.refusal = why + ": " + holding;
  return out;
}

ReachResult PolicyStep::Impl::plan_reach(ReachRequest request, const OccupancyMap& map,
                                         const std::optional<Eigen::Isometry3d>& X_BE_goal) const {
  ReachResult r = reacher.reach(request, map);
  if (r.status == ReachStatus::kGoalInCollision && X_BE_goal) {
    // The policy would ask for the same target at the next step, and the arm would hold for
    // ever: the same pose with the elbow elsewhere may be free.
    request.q_goal.reset();
    request.X_BE_goal = *X_BE_goal;
    request.random_ik_starts = kRandomIkStarts;
    ReachResult other = reacher.reach(request, map);
    // Otherwise the first answer says more: the pose itself may be out of reach (the chunk's
    // IK target was IK's nearest configuration).
    if (other.ok()) {
      r = std::move(other);
    } else {
      r.message += " (nor is another IK solution of its pose: " + std::string(to_string(other.status)) + ")";
    }
  }
  return r;
}

StepCommand PolicyStep::Impl::reach_result(StepCommand out, const PolicyInput& in) {
  PendingReach& p = *pending_reach;
  const bool to_rest = p.why == ReachWhy::kBetweenMotions;
  const std::string why = reach_text(p.why);
  if (p.result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) {
    out.refusal = fmt::format("{}: holding while OMPL plans a reach ({:.0f} ms so far)", why, ms_since(p.started));
    return out;
  }
  const ReachResult r = p.result.get();  // rethrows the worker's exception
  const Eigen::VectorXd q_start = p.q_start;
  const std::size_t planned_for = p.subtask;
  pending_reach.reset();
  if (planned_for != subtask) {
    // The motion it went around for ended while OMPL planned: the next one starts from rest.
    out.refusal = fmt::format("{}: reach planned for motion {}, which is done: dropped", why, planned_for + 1);
    return out;
  }
  if (to_rest) return_to_rest = false;  // reached or not, the policy goes on next
  out.reach = r.status;
  logger()->debug("{} at t = {:.2f} s: reach {} in {:.1f} ms{}", why, in.robot.stamp_s, to_string(r.status),
                  r.total_time_ms, r.message.empty() ? "" : ": " + r.message);
  if (!r.ok()) {
    out.refusal = why + ": reach: " + to_string(r.status) + ": " + r.message;
    if (to_rest) logger()->info("no way back to the rest posture ({}): the policy goes on", out.refusal);
    return out;
  }
  if ((in.robot.q - q_start).cwiseAbs().maxCoeff() >= kHandoffToleranceRad) {
    // Pushed, or a hold that did not hold: the plan starts where the arm is no longer.
    out.refusal = fmt::format("{}: reach: the arm moved {:.3f} rad from the plan's start while OMPL planned", why,
                              (in.robot.q - q_start).cwiseAbs().maxCoeff());
    return out;
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(in.robot.q.size());
  const ValidationResult v = validate_trajectory(r.trajectory, robot.limits(), JointStart{q_start, zero, zero});
  if (!v.valid) {
    out.refusal = why + ": reach: validation: " + v.message();
    return out;
  }
  out.trajectory = r.trajectory;
  // The policy takes over for the last period, from the state the reach ends in (at rest).
  reaching_until_s = in.robot.stamp_s + r.trajectory.duration_s() - period_s;
  logger()->debug("{} at t = {:.2f} s: reach sent, {:.2f} s long; the policy takes over at t = {:.2f} s", why,
                  in.robot.stamp_s, r.trajectory.duration_s(), *reaching_until_s);
  return out;
}

PolicyStep::PolicyStep(const RobotModel& robot, const std::string& checkpoint, const std::string& catalog_path,
                       const std::string& lexicon_path, double period_s, Execution execution)
    : impl_(std::make_unique<Impl>(robot, checkpoint, catalog_path, lexicon_path, period_s, execution)) {}
PolicyStep::~PolicyStep() = default;

const CavlaPolicy& PolicyStep::policy() const { return impl_->policy; }
const TaskContext& PolicyStep::task() const { return impl_->task; }
void PolicyStep::held() { impl_->restart(); }

double PolicyStep::detect(const PolicyInput& in) {
  Impl& m = *impl_;
  if (!m.roi) throw InvalidArgument("PolicyStep::detect before reset(task)");
  const ModelOptions& model = m.policy.info().model;
  const auto frame = in.frames.find(model.static_camera);
  const auto camera = in.cameras.find(model.static_camera);
  if (m.roi->detected() || frame == in.frames.end() || camera == in.cameras.end()) return 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  m.roi->step(frame->second, camera->second, in.robot.q);  // its ROI is the first step's to compute
  return ms_since(t0);
}

void PolicyStep::reset(const TaskSpec& task) {
  Impl& m = *impl_;
  const Entities e = m.extractor.extract(task.language, Vocabulary::from_task(task));
  NarrativeContext context;
  for (const auto& x : e.objects) context.objects.push_back(x.span.text);
  for (const auto& x : e.locations) context.locations.push_back(x.span.text);
  const Narrative narrative = m.narrator.narrate(task.language, context);
  RoiOptions options;
  options.grid_rows = options.grid_cols = m.policy.info().model.static_grid;
  const std::vector<std::string> names = entity_instances(e, task);
  m.roi = std::make_unique<TaskRoi>(m.catalog, m.robot, names, instance_types(task), options);
  std::vector<std::string> places;
  for (const Entity& x : e.locations) places.push_back(entity_instance(x, task));
  m.roi->set_places(std::move(places));
  m.roi->set_entity_position(entity_position_from(m.policy.info().model.entity_position));
  m.roi->set_hold_hidden(m.policy.info().model.hold_hidden_entities);
  std::vector<std::size_t> every(names.size());
  for (std::size_t k = 0; k < names.size(); ++k) every[k] = k;
  m.subtasks = narrative.subtasks();
  m.subtask_entities.clear();
  for (const Narrative& sub : m.subtasks) {
    // The entities the subtask's steps name, objects first (a compound names each once).
    const std::string text = lower_case(sub.text());
    std::vector<std::size_t> ids;
    for (const auto* list : {&e.objects, &e.locations}) {
      for (const Entity& x : *list) {
        if (text.find(lower_case(x.span.text)) == std::string::npos) continue;
        const auto k =
            static_cast<std::size_t>(std::find(names.begin(), names.end(), entity_instance(x, task)) - names.begin());
        if (k < names.size() && std::find(ids.begin(), ids.end(), k) == ids.end()) ids.push_back(k);
      }
    }
    m.subtask_entities.push_back(m.subtasks.size() > 1 && !ids.empty() ? ids : every);
  }
  m.task.instruction = task.language;
  m.gripper_closed = false;
  m.positions_B.clear();
  m.reaching_until_s.reset();
  m.pending_reach.reset();  // waits for a plan under way
  m.begin_subtask(0);
  m.restart();
}

StepCommand PolicyStep::step(const PolicyInput& in, bool smooth,
                             std::optional<std::chrono::steady_clock::time_point> started) {
  Impl& m = *impl_;
  if (!m.roi) throw InvalidArgument("PolicyStep::step before reset(task)");
  StepCommand out = plan(in, smooth, started.value_or(std::chrono::steady_clock::now()));
  // Only a step whose chunk goes out counts: a hold, a refusal or a reach is the loop's doing,
  // and says why itself.
  if (smooth && !out.chunk.waypoints.empty() && (out.trajectory || out.keep_running)) {
    out.still_s = m.stall.update(in.robot.X_BE.translation(), !m.gripper_closed, in.robot.stamp_s);
    out.stall_began = m.stall.began();
    if (out.stall_began) {
      const Eigen::Vector3d& p = m.stall.anchor_B();
      logger()->info(
          "stalled at t = {:.2f} s: the open hand has stood within {:.1f} cm of ({:.3f}, {:.3f}, {:.3f}) m for "
          "{:.1f} s while its chunks went out",
          in.robot.stamp_s, 100.0 * m.stall.limits().radius_m, p.x(), p.y(), p.z(), *out.still_s);
    }
  }
  return out;
}

StepCommand PolicyStep::plan(const PolicyInput& in, bool smooth, std::chrono::steady_clock::time_point step_start) {
  Impl& m = *impl_;
  const ModelOptions& model = m.policy.info().model;
  StepCommand out;
  auto t0 = std::chrono::steady_clock::now();
  const auto frame = in.frames.find(model.static_camera);
  const auto camera = in.cameras.find(model.static_camera);
  const bool sees = frame != in.frames.end() && camera != in.cameras.end();
  std::optional<RoiMask> roi;  // also what is not an obstacle
  std::optional<Eigen::MatrixXf> roi_weights;
  std::optional<Mask> aside;                  // what the whole arm keeps clear of
  std::optional<Image<float>> aside_depth_m;  // what it is read from, when not the frame's depth
  if (sees && (model.use_roi || smooth)) {
    TaskRoi::Step r = m.roi->step(frame->second, camera->second, in.robot.q);
    roi = std::move(r.roi);
    roi_weights = r.focus_roi ? r.focus_roi->patch_weights : roi->patch_weights;
    m.positions_B = std::move(r.entity_positions_B);
    aside = std::move(r.aside);
    aside_depth_m = std::move(r.aside_depth_m);
    for (const std::string& name : r.held) {
      logger()->debug("held at t = {:.2f} s: {} read from its last clear view (something in front hides it)",
                      in.robot.stamp_s, name);
    }
    // The next motion from this step on (its focused ROI from the next frame).
    if (m.subtask + 1 < m.subtasks.size() && m.motion_done(in.robot)) m.begin_subtask(m.subtask + 1);
    m.task.entity_positions_B.clear();
    for (std::size_t k : m.subtask_entities[m.subtask]) m.task.entity_positions_B.push_back(m.positions_B[k]);
    if (logger()->should_log(spdlog::level::debug)) {
      std::string where;
      for (std::size_t i = 0; i < m.positions_B.size(); ++i) {
        const auto& p = m.positions_B[i];
        where += (i ? ", " : "") + m.roi->names()[i] +
                 (p ? fmt::format(" ({:.3f}, {:.3f}, {:.3f})", p->x(), p->y(), p->z()) : std::string(" unseen"));
      }
      logger()->debug("entities at t = {:.2f} s: {}", in.robot.stamp_s, where);
    }
  }
  if (model.use_roi && roi_weights) m.task.roi_weights = std::move(roi_weights);
  out.times.roi_ms = ms_since(t0);
  // While the loop holds for OMPL, follows its reach, or goes back to rest between motions, the
  // arm does not follow the policy: no network, and the gripper keeps its last command. A chunk
  // computed meanwhile would be blended, once the reach ends, into chunks from states the arm
  // has left, and its gripper would go out: on the way back to rest after a compound's first
  // motion the policy, still above what it released, asked for a close at most steps (dev seed
  // 2000), and the bench's fingers followed.
  out.gripper_width_m = m.gripper_closed ? 0.0 : m.robot.gripper_max_width_m();
  out.subtask = m.subtask;
  if (m.pending_reach && smooth) {  // the arm holds at rest
    t0 = std::chrono::steady_clock::now();
    StepCommand r = m.reach_result(std::move(out), in);
    r.times.reach_ms = ms_since(t0);
    return r;
  }
  if (m.reaching_until_s && smooth) {
    if (in.robot.stamp_s < *m.reaching_until_s) {
      out.keep_running = true;
      out.refusal = "reaching around an obstacle";
      return out;
    }
    m.reaching_until_s.reset();  // its last period: the policy takes over, its ensemble empty
  }
  const bool sees_roi = sees && roi && roi->coverage != RoiCoverage::kEmpty &&
                        roi->mask.width == frame->second.depth.width && roi->mask.height == frame->second.depth.height;
  if (m.return_to_rest && smooth) {
    // Around what the camera sees outside every entity's ROI (an empty map without it). Moving,
    // the step holds first; a way OMPL does not find leaves the policy to go on from here.
    t0 = std::chrono::steady_clock::now();
    const OccupancyMap map =
        sees_roi ? obstacle_map(m.projector, frame->second, camera->second, roi->mask, m.robot, in.robot.q)
                 : OccupancyMap::from_points({}, kObstacleVoxelM);
    // The hand leaves from what it has just released: nothing is set aside for it.
    StepCommand r = m.reach_around(std::move(out), in, m.robot.rest_posture(), map, nullptr, kObstaclePaddingM,
                                   ReachWhy::kBetweenMotions, "holding to plan the way back to the rest posture");
    r.times.reach_ms = ms_since(t0);
    return r;
  }
  out.chunk = m.policy.act(in, m.task);
  if (m.ensemble) {
    out.chunk = m.ensemble->blend(out.chunk, in.robot.stamp_s);
    logger()->debug("chunk at t = {:.2f} s ensembled with {} earlier", in.robot.stamp_s, m.ensemble->blended());
  }
  m.gripper_closed = gripper_command(out.chunk) >= 0.5;
  if (logger()->should_log(spdlog::level::debug)) {
    std::string g;
    std::string d;  // how far each waypoint is from the TCP now: the speed the chunk asks for
    for (const Waypoint& w : out.chunk.waypoints) {
      g += fmt::format(" {:.2f}", w.gripper);
      d += fmt::format(" {:.1f}", 1000.0 * (w.X_BE.translation() - in.robot.X_BE.translation()).norm());
    }
    logger()->debug("chunk at t = {:.2f} s: gripper{}; mm from the TCP{}", in.robot.stamp_s, g, d);
  }
  out.times.depth_ms = m.policy.last_times().depth_ms;
  out.times.network_ms = m.policy.last_times().network_ms;
  out.gripper_width_m = m.gripper_closed ? 0.0 : m.robot.gripper_max_width_m();
  if (!smooth) return out;
  // Closed loop: each step's chunk replaces the running trajectory.
  t0 = std::chrono::steady_clock::now();
  SmoothingRequest request;
  const double gripper = out.chunk.waypoints.front().gripper;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(in.robot.q.size());
  const Eigen::VectorXd dq = in.robot.dq.size() == in.robot.q.size() ? in.robot.dq : zero;
  request.current = SmoothingRequest::joint_state(in.robot.q, dq, zero, gripper);
  if (m.last) {
    // Hand-off from the running trajectory where the controller is now, unless the arm is not
    // where that trajectory says (a stop, a hold, a collision): then from the measured state.
    const double dt = in.robot.stamp_s - m.last_stamp_s;
    if (dt > 0.0 && dt < m.last->trajectory.duration_s()) {
      const SmoothingStart planned = m.last->state_at(dt, gripper);
      if ((planned.position - in.robot.q).cwiseAbs().maxCoeff() < kHandoffToleranceRad) {
        request.current = planned;
        request.warm_start = m.last->spline;
        request.warm_start_offset_s = dt;
        out.warm_start = true;
      }
    }
  }
  request.chunk = out.chunk;
  out.clamped_waypoints = clamp_to_workspace(request.chunk, m.robot.limits(), kWorkspaceMarginM);
  if (out.clamped_waypoints > 0) {
    logger()->debug("chunk at t = {:.2f} s: {} waypoints moved into the workspace (lowest z asked {:.3f} m)",
                    in.robot.stamp_s, out.clamped_waypoints,
                    std::min_element(out.chunk.waypoints.begin(), out.chunk.waypoints.end(),
                                     [](const Waypoint& a, const Waypoint& b) {
                                       return a.X_BE.translation().z() < b.X_BE.translation().z();
                                     })
                        ->X_BE.translation()
                        .z());
  }
  // Inverse kinematics first, chained from the start: tracking joint targets makes the problem
  // quadratic, which Ipopt solves in a few iterations instead of tens through forward
  // kinematics. A pose IK cannot reach exactly (a joint limit, out of reach) keeps IK's nearest
  // configuration: the acceptance check below measures the poses the trajectory really meets.
  request.joint_targets = chained_ik(m.robot, request.current.position, request.chunk);
  // Smoothing's time is the joint targets' and the solve's, not the blocked check's between.
  const double targets_ms = ms_since(t0);
  // Blocked: the straight way through the joint targets passes an obstacle the task does not
  // name. OMPL then plans around it to the chunk's last target.
  // Without the task's entities (nothing detected: the ROI is the whole image) every point
  // could be the target, so there is no telling obstacles apart and no check.
  if (sees_roi) {
    t0 = std::chrono::steady_clock::now();
    const OccupancyMap map = obstacle_map(m.projector, frame->second, camera->second, roi->mask, m.robot, in.robot.q);
    // A chunk that ends beside an obstacle (grasping next to a taller box) is gone to with the
    // clearance its end keeps: with the full padding its goal would be refused at every step,
    // and the arm would hold for the rest of the episode. Closer than the least, the chunk gets
    // a floor (floored_chunk); it is refused only where no floor helps.
    // A compound's objects outside the current motion are obstacles for the whole arm, the hand
    // included, unless the hand is already that close to one (it set it down a moment ago: a
    // check from where it is would refuse every way out) or the chunk ends beside one (the
    // policy sets the next object down by it).
    std::optional<OccupancyMap> aside_map;
    if (aside) {
      aside_map = set_aside_map(m.projector, aside_depth_m ? *aside_depth_m : frame->second.depth, camera->second,
                                *aside, m.robot, in.robot.q);
      if (CollisionChecker(m.robot, *aside_map, kObstaclePaddingM).collides(in.robot.q)) {  // every capsule
        logger()->debug("chunk at t = {:.2f} s: the arm is within {:.1f} cm of an object set aside: not checked",
                        in.robot.stamp_s, 100.0 * kObstaclePaddingM);
        aside_map.reset();
      }
    }
    const OccupancyMap* whole_arm = aside_map ? &*aside_map : nullptr;
    std::optional<double> to_goal;
    for (;;) {
      const CollisionChecker arm(m.robot, map, kObstaclePaddingM, /*check_end_effector=*/false, whole_arm);
      to_goal = padding_to_goal(arm, request.joint_targets.back(), kObstaclePaddingM, kMinObstaclePaddingM,
                                kGoalClearanceMarginM);
      if (!to_goal) {
        // Closer than the least: refused, the policy would ask the same again from the held arm.
        if (auto floored =
                floored_chunk(m.robot, arm, request.current.position, request.chunk, kObstaclePaddingM,
                              kMinObstaclePaddingM, kGoalClearanceMarginM, ChunkFloor{kFloorStepM, kMaxFloorRaiseM})) {
          const Eigen::Vector3d p = request.chunk.waypoints.back().X_BE.translation();
          logger()->debug(
              "chunk at t = {:.2f} s ends at ({:.3f}, {:.3f}, {:.3f}) m, {:.1f} cm from an obstacle: floored "
              "{:.1f} cm above its end",
              in.robot.stamp_s, p.x(), p.y(), p.z(),
              100.0 * arm.clearance(request.joint_targets.back(), kObstaclePaddingM).value_or(0.0),
              100.0 * floored->raise_m);
          request.chunk = std::move(floored->chunk);
          request.joint_targets = std::move(floored->joint_targets);
          out.floor_raise_m = floored->raise_m;
          to_goal = floored->padding_m;
        }
      }
      if (to_goal || whole_arm == nullptr) break;
      logger()->debug("chunk at t = {:.2f} s ends beside an object set aside: not checked against it",
                      in.robot.stamp_s);
      whole_arm = nullptr;
    }
    const double padding_m = to_goal.value_or(kObstaclePaddingM);
    if (padding_m < kObstaclePaddingM) {
      logger()->debug("chunk at t = {:.2f} s ends {:.1f} cm from an obstacle: {:.1f} cm of padding on the way",
                      in.robot.stamp_s, 100.0 * (padding_m + kGoalClearanceMarginM), 100.0 * padding_m);
    }
    const CollisionChecker checker(m.robot, map, padding_m, /*check_end_effector=*/false, whole_arm);
    if (checker.path_collides(request.current.position, request.joint_targets, kBlockedCheckStepRad)) {
      const Eigen::Isometry3d X_BE_last = request.chunk.waypoints.back().X_BE;  // floored, clamped
      StepCommand r = m.reach_around(std::move(out), in, request.joint_targets.back(), map, whole_arm, padding_m,
                                     ReachWhy::kBlocked,
                                     fmt::format("the arm's way to the chunk passes within {:.1f} cm of an obstacle "
                                                 "in the point cloud; holding to plan around it",
                                                 100.0 * padding_m),
                                     X_BE_last);
      r.times.reach_ms = ms_since(t0);
      return r;
    }
    out.times.reach_ms = ms_since(t0);
  }
  // A chunk that starts far from the arm (after a hold, or when the policy jumps ahead) is
  // reached slowly rather than refused: only its first period runs before the next replan.
  request.options.max_time_scale = kLoopMaxTimeScale;
  request.options.position_margin_rad = kLoopPositionMarginRad;
  // Smoothing gets what the step's earlier stages left of the period, less what comes after
  // it, so that a slow network or ROI shortens smoothing instead of making the step late.
  request.options.time_budget_s = std::clamp(m.period_s - kLoopOutsideSmoothingS - ms_since(step_start) / 1000.0,
                                             kLoopMinSmoothingBudgetS, kLoopSmoothingBudgetS);
  request.options.monotone_barrier = true;
  // The loop replans every step: a trajectory that heads for the chunk within a few centimetres
  // moves the arm, and the next chunk corrects it; refusing it holds the arm where the policy
  // asks the same again.
  request.options.max_waypoint_error_m = kLoopWaypointErrorM;
  request.options.max_waypoint_error_rad = kLoopWaypointErrorRad;
  t0 = std::chrono::steady_clock::now();
  SmoothingResult r = m.smoother.smooth(request);
  out.solver_iterations = r.iterations;
  if (r.status == SmoothingStatus::kTimedOut) {
    // Late is not wrong: the running trajectory was validated when it was sent.
    const double into_s = in.robot.stamp_s - m.last_stamp_s;
    if (m.last && into_s + out.chunk.period_s < m.last->trajectory.duration_s()) {
      out.times.smooth_ms = targets_ms + ms_since(t0);
      out.refusal = "smoothing: " + r.message;
      out.keep_running = true;
      return out;
    }
    // Nothing left to run: holding would leave the arm where the next step's smoothing, cold
    // again, times out again (a chunk from rest takes 15 to 35 Ipopt iterations; on two cores
    // shared with the bench 1,028 of 3,041 steps held so). The targets' own spline instead,
    // validated below like any other; the next step hands off from it, warm.
    const std::string timed_out = r.message;
    r = m.smoother.follow_targets(request);
    out.followed_targets = r.ok();
    if (!r.ok()) r.message = timed_out + "; following the targets instead: " + r.message;
  }
  out.times.smooth_ms = targets_ms + ms_since(t0);
  out.time_scale = r.time_scale;
  if (!r.ok()) {
    out.refusal = "smoothing: " + r.message;
    m.restart();  // the controller stops at the end of what it has: start afresh
    return out;
  }
  // The last gate: limits, and continuity with the state the trajectory starts from.
  t0 = std::chrono::steady_clock::now();
  const ValidationResult v =
      validate_trajectory(r.trajectory, m.robot.limits(),
                          JointStart{request.current.position, request.current.velocity, request.current.acceleration});
  out.times.validate_ms = ms_since(t0);
  if (!v.valid) {
    m.restart();
    out.refusal = "validation: " + v.message();
    return out;
  }
  out.trajectory = r.trajectory;
  m.last = r;
  m.last_stamp_s = in.robot.stamp_s;
  return out;
}

namespace {

class LearnedPolicy : public Policy {
 public:
  LearnedPolicy(const BenchSetup& setup, const std::string& checkpoint, const std::string& catalog,
                const std::string& lexicon, double period_s, Execution execution)
      : step_(setup.robot, checkpoint, catalog, lexicon, period_s, execution),
        execution_(execution, period_s),
        name_("checkpoint:" + checkpoint + execution_suffix(execution)) {}

  std::string name() const override { return name_; }
  void reset(const TaskSpec& task, const Simulation&) override {
    step_.reset(task);
    execution_.held();
    detected_ = false;
    stalls_.clear();
    still_s_ = 0.0;
  }

  /// Where the policy stalled (StepCommand::stall_began), and whether it still stood there last.
  std::string remarks() const override {
    if (stalls_.empty()) return {};
    const double stall_s = StallWatch::Limits{}.after_s;
    std::string out = fmt::format("the open hand stood still for {:.0f} s while its chunks went out from ", stall_s);
    for (std::size_t i = 0; i < stalls_.size(); ++i) out += (i ? ", " : "") + stalls_[i];
    if (still_s_ >= stall_s) out += fmt::format("; it stood there at the end, {:.1f} s in all", still_s_);
    return out;
  }

  PolicyCommand act(const Observation& obs, const Simulation& sim) override {
    // Open loop: the running chunk goes on (the bench has no watchdog, so nothing is re-sent).
    if (!execution_.plans(obs.robot.stamp_s)) return {};
    PolicyInput in;
    in.robot = obs.robot;
    for (const auto& [name, frame] : obs.frames) {
      in.frames[name] = frame;
      // The bench's calibration: a real robot has its cameras' models too.
      in.cameras[name] = sim.camera_model(name, frame.rgb.width, frame.rgb.height);
    }
    if (!detected_) {  // once per task, as `cavla run` does before its first step
      step_.detect(in);
      detected_ = true;
    }
    StepCommand s = step_.step(in);
    if (s.stall_began) {
      const Eigen::Vector3d p = obs.robot.X_BE.translation();
      stalls_.push_back(fmt::format("t = {:.2f} s (the TCP at {:.3f}, {:.3f}, {:.3f} m)",
                                    obs.robot.stamp_s - *s.still_s, p.x(), p.y(), p.z()));
    }
    if (s.still_s) still_s_ = *s.still_s;  // steps whose chunk did not go out leave it
    PolicyCommand cmd;
    if (s.trajectory) {
      execution_.sent(*s.trajectory, obs.robot.stamp_s);
      cmd.trajectory = std::move(*s.trajectory);
    }
    // A refusal holds the arm, as `cavla run` does over DDS; a step that keeps the running
    // trajectory (a reach under way, smoothing late) does not.
    cmd.hold = !s.trajectory && !s.keep_running;
    if (cmd.hold) execution_.held();
    if (cmd.hold && !s.refusal.empty()) logger()->debug("held at t = {:.2f} s: {}", obs.robot.stamp_s, s.refusal);
    cmd.gripper_width_m = s.gripper_width_m;
    return cmd;
  }

 private:
  PolicyStep step_;
  ChunkExecution execution_;
  std::string name_;
  bool detected_ = false;
  std::vector<std::string> stalls_;  ///< when and where each stall of the episode began
  double still_s_ = 0.0;             ///< the open hand's stillness at the last step whose chunk went out
};

}  // namespace

PolicyFactory learned_policy_factory(const std::string& checkpoint, const std::string& catalog_path,
                                     const std::string& lexicon_path, double period_s, Execution execution) {
  CavlaPolicy::load(checkpoint);  // a bad checkpoint fails here, before any episode
  return [=](const BenchSetup& setup) -> std::unique_ptr<Policy> {
    return std::make_unique<LearnedPolicy>(setup, checkpoint, catalog_path, lexicon_path, period_s, execution);
  };
}

RowMatrixXd predict_waypoints(const std::string& checkpoint, const EpisodeFileInfo& info, const Episode& e,
                              const RobotModel& robot, const std::string& catalog_path,
                              const std::string& lexicon_path) {
  if (info.bddl_file_content.empty()) throw InvalidArgument("the episode has no BDDL task (its entities name the ROI)");
  // No smoothing here, so the period only has to be valid: the bench records at its control rate.
  // Each prediction on its own: blending would mix in the earlier steps' (this measures the network).
  PolicyStep step(robot, checkpoint, catalog_path, lexicon_path, RolloutOptions{}.control_period_s,
                  Execution::kClosedLoop);
  step.reset(parse_bddl(info.bddl_file_content, info.bddl_file_name));
  const ModelOptions& m = step.policy().info().model;
  RowMatrixXd out = e.waypoints;
  for (int t = 0; t + 1 < e.length(); ++t) {
    const Waypoint p = step.step(recorded_input(info, e, m.cameras, t), false).chunk.waypoints.front();
    const Eigen::Quaterniond q(p.X_BE.linear());
    out.row(t + 1) << p.X_BE.translation().x(), p.X_BE.translation().y(), p.X_BE.translation().z(), q.w(), q.x(), q.y(),
        q.z(), p.gripper;
  }
  return out;
}

}  // namespace cavla::cli
