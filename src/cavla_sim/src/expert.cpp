#include "cavla_sim/expert.hpp"

#include <algorithm>
#include <cavla_common/placement.hpp>
#include <cavla_common/rotation.hpp>
#include <cavla_waypoints/reference_path.hpp>
#include <cmath>
#include <functional>
#include <sstream>

#include "cavla_sim/errors.hpp"
#include "cavla_sim/simulation.hpp"

namespace cavla {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// One pick and place, from a goal atom.
struct Pick {
  std::string object;
  std::string support;                                 ///< the object or region the goal names
  bool inside = false;                                 ///< In: into a container
  Eigen::Vector2d offset_m = Eigen::Vector2d::Zero();  ///< from the support's centre (shared targets)
};

/// The base axis a box's short side lies along (the fingers close across it); -1 for shapes
/// that can be grasped at any yaw.
int short_axis(const PlacedObject& o) {
  if (o.shape == "cylinder") return -1;
  return o.size_m.x() <= o.size_m.y() ? 0 : 1;
}

enum class Phase { kApproach, kDescend, kClose, kLift, kTransfer, kLower, kOpen, kRetreat, kDone };

const char* phase_name(Phase p) {
  static const char* names[] = {"approach", "descend", "close", "lift", "transfer", "lower", "open", "retreat", "done"};
  return names[static_cast<int>(p)];
}

double yaw_of(const Eigen::Matrix3d& R) { return std::atan2(R(1, 0), R(0, 0)); }

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

}  // namespace

struct ScriptedExpert::Impl {
  RobotModel robot;
  ExpertOptions options;
  WaypointSmoother smoother;
  Reacher reacher;

  TaskSpec task;
  std::vector<Pick> picks;
  std::size_t index = 0;
  Phase phase = Phase::kApproach;
  double wait_until_s = -1.0;
  std::string failure;
  // The current grasp: TCP height above the object's base, and the TCP yaw.
  double grasp_height_m = 0.0;
  double grasp_yaw_rad = 0.0;
  double carry_z_m = 0.3;
  bool backed_off = false;  // the approach of this pick has backed off upwards once

  Impl(const RobotModel& r, const ExpertOptions& o) : robot(r), options(o), smoother(r), reacher(r, o.seed) {}

  /// The TCP pointing down, turned about z to `yaw`: the rest posture's orientation, re-yawed.
  Eigen::Matrix3d down(double yaw) const {
    const Eigen::Matrix3d R_rest = robot.forward_kinematics(robot.rest_posture()).linear();
    return Eigen::AngleAxisd(yaw - yaw_of(R_rest), Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_rest;
  }

  /// Where the support of a pick is: centre (base frame) and top height.
  void support_of(const Simulation& sim, const Pick& p, Eigen::Vector2d& centre, double& top) const {
    for (const auto& o : sim.scene().objects) {
      if (o.name == p.support) {
        const Eigen::Vector3d x = sim.object_pose(o.name).translation();
        centre = x.head<2>();
        top = x.z() + (o.shape == "basket" ? 0.006 : o.size_m.z());
        return;
      }
    }
    const Region* r = task.find_region(p.support);
    if (!r) throw SimError(task.source + ": the expert cannot find '" + p.support + "'");
    for (const auto& o : sim.scene().objects) {
      if (o.name == r->target) {
        const Eigen::Vector3d x = sim.object_pose(o.name).translation();
        centre = x.head<2>();
        top = x.z() + (o.shape == "basket" ? 0.006 : o.size_m.z());
        return;
      }
    }
    if (r->ranges.empty()) throw SimError(task.source + ": region '" + p.support + "' has no ranges");
    const auto& g = r->ranges.front();
    centre = sim.scene().table_centre_m + 0.5 * Eigen::Vector2d(g[0] + g[2], g[1] + g[3]);
    top = 0.0;
  }

  /// The flat area a pick's goal names (itself, or as the target of the region), or null.
  const PlacedObject* support_area(const Simulation& sim, const Pick& p) const {
    const Region* r = task.find_region(p.support);
    const std::string name = r ? r->target : p.support;
    for (const auto& o : sim.scene().objects) {
      if (o.name == name) return o.shape == "area" ? &o : nullptr;
    }
    return nullptr;
  }

  /// Where on `area` there is room for `held`, from its centre (m): the footprints of the solid
  /// objects standing on it (within kOnPlaceM of its extent), 5 mm apart, are what is taken.
  Eigen::Vector2d room_on(const Simulation& sim, const PlacedObject& area, const std::string& held) const {
    const Eigen::Isometry3d X_BA = sim.object_pose(area.name);
    const Eigen::Isometry3d X_AB = X_BA.inverse();
    const Eigen::Vector2d half_A = 0.5 * area.size_m.head<2>();
    std::vector<Eigen::Vector2f> taken;
    const double step = 0.005;
    for (const auto& o : sim.scene().objects) {
      if (o.name == held || o.shape == "area") continue;
      const Eigen::Isometry3d X_BO = sim.object_pose(o.name);
      const Eigen::Vector2d h = 0.5 * o.size_m.head<2>();
      for (double x = -h.x(); x <= h.x() + 1e-9; x += step) {
        for (double y = -h.y(); y <= h.y() + 1e-9; y += step) {
          if (o.shape == "cylinder" && std::hypot(x, y) > h.x() + 1e-9) continue;
          const Eigen::Vector3d p_B = X_BO * Eigen::Vector3d(x, y, 0.0);
          const Eigen::Vector3d p_A = X_AB * p_B;
          if ((p_A.head<2>().cwiseAbs() - half_A).maxCoeff() <= kOnPlaceM) taken.push_back(p_B.head<2>().cast<float>());
        }
      }
    }
    const Eigen::Vector2f centre = X_BA.translation().head<2>().cast<float>();
    const Eigen::Vector2f half = (half_A.cast<float>().array() - static_cast<float>(kFreeSpotMarginM)).cwiseMax(0.0f);
    return (free_spot_xy(centre, half, taken, kFreeSpotCellM) - centre).cast<double>();
  }

  const PlacedObject& placed(const Simulation& sim, const std::string& name) const {
    for (const auto& o : sim.scene().objects) {
      if (o.name == name) return o;
    }
    throw SimError(task.source + ": the expert cannot find object '" + name + "'");
  }

  /// Surface points of every solid object except `skip`, plus the table top, for the reacher.
  OccupancyMap obstacles(const Simulation& sim, const std::string& skip) const {
    std::vector<Eigen::Vector3d> points;
    const double step = 0.015;
    for (const auto& o : sim.scene().objects) {
      if (o.name == skip || o.shape == "area") continue;
      const Eigen::Isometry3d X = sim.object_pose(o.name);
      const Eigen::Vector3d h = 0.5 * o.size_m;
      for (double x = -h.x(); x <= h.x() + 1e-9; x += step) {
        for (double y = -h.y(); y <= h.y() + 1e-9; y += step) {
          for (double z = 0.0; z <= o.size_m.z() + 1e-9; z += step) {
            const bool surface =
                std::abs(std::abs(x) - h.x()) < step || std::abs(std::abs(y) - h.y()) < step || z + step > o.size_m.z();
            if (surface) points.push_back(X * Eigen::Vector3d(x, y, z));
          }
        }
      }
    }
    const Eigen::Vector2d c = sim.scene().table_centre_m;
    for (double x = c.x() - 0.35; x <= c.x() + 0.35; x += 0.03) {
      for (double y = c.y() - 0.55; y <= c.y() + 0.55; y += 0.03) points.emplace_back(x, y, -0.01);
    }
    return OccupancyMap::from_points(points, 0.01);
  }

  /// A straight minimum-jerk move of the TCP to `X_goal`, smoothed into a joint trajectory.
  std::optional<Trajectory> straight(const RobotState& s, const Eigen::Isometry3d& X_goal, double gripper) {
    const Eigen::Vector3d dp = X_goal.translation() - s.X_BE.translation();
    const double yaw = wrap(yaw_of(X_goal.linear()) - yaw_of(s.X_BE.linear()));
    const double T = std::max(0.4, 1.6 * dp.norm() / options.speed_m_s + std::abs(yaw) / 1.0);
    const int K = std::max(2, static_cast<int>(std::ceil(T / 0.05)));
    // Start from the measured pose but with the goal's tilt: both point down, so only yaw and
    // translation change along the way.
    Eigen::Isometry3d X0 = s.X_BE;
    X0.linear() = down(yaw_of(s.X_BE.linear()));
    ActionChunk chunk = min_jerk_chunk(X0, dp, K, yaw, 0.05);
    for (auto& w : chunk.waypoints) w.gripper = gripper;
    SmoothingRequest request;
    request.current = SmoothingRequest::joint_state(s.q, Eigen::VectorXd::Zero(s.q.size()),
                                                    Eigen::VectorXd::Zero(s.q.size()), gripper);
    request.chunk = chunk;
    request.options.final_chunk = true;
    request.options.max_time_scale = 8.0;
    const SmoothingResult r = smoother.smooth(request);
    if (!r.ok()) {
      failure = std::string(phase_name(phase)) + ": smoothing " + to_string(r.status) + ": " + r.message;
      return std::nullopt;
    }
    if (r.max_position_error_m > 0.005) {
      std::ostringstream m;
      m << phase_name(phase) << ": the smoothed path misses a waypoint by " << r.max_position_error_m * 1e3 << " mm";
      failure = m.str();
      return std::nullopt;
    }
    return r.trajectory;
  }

  /// A collision-free move to `X_goal` around the other objects.
  std::optional<Trajectory> reach(const Simulation& sim, const RobotState& s, const Eigen::Isometry3d& X_goal,
                                  const std::string& skip, double gripper, ReachStatus* status = nullptr) {
    ReachRequest request;
    request.q_start = s.q;
    request.X_BE_goal = X_goal;
    request.planning_budget_s = 2.0;
    request.padding_m = 0.01;
    const OccupancyMap map = obstacles(sim, skip);
    const ReachResult r = reacher.reach(request, map);
    if (status) *status = r.status;
    if (!r.ok()) {
      // A start or goal in collision names the link and the voxel (Contact).
      failure = std::string(phase_name(phase)) + ": reach " + to_string(r.status) + ": " + r.message;
      return std::nullopt;
    }
    Trajectory t = r.trajectory;
    t.joint_names = robot.joint_names();
    for (auto& sample : t.samples) sample.gripper = gripper;
    return t;
  }

  Eigen::Isometry3d pose(const Eigen::Vector3d& p, double yaw) const {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = down(yaw);
    X.translation() = p;
    return X;
  }

  /// The grasp of the current object: yaw across its short side (closest to the current yaw)
  /// and height.
  Eigen::Isometry3d grasp_pose(const Simulation& sim, const RobotState& s) {
    const Pick& p = picks[index];
    const PlacedObject& o = placed(sim, p.object);
    const Eigen::Isometry3d X_BO = sim.object_pose(p.object);
    // The fingers close along the TCP's y axis; it must lie along the object's short side.
    const double object_yaw = yaw_of(X_BO.linear());
    const Eigen::Matrix3d R0 = down(0.0);
    const double finger_yaw0 = std::atan2(R0(1, 1), R0(0, 1));  // finger axis yaw at TCP yaw 0
    const double current = yaw_of(s.X_BE.linear());
    const int axis = short_axis(o) >= 0 ? short_axis(o) : freest_axis(sim, o);
    const double finger_yaw = (short_axis(o) >= 0 ? object_yaw : 0.0) + (axis == 0 ? 0.0 : kPi / 2);
    double best_cost = 1e9;
    for (int k = -2; k <= 2; ++k) {
      const double yaw = wrap(finger_yaw - finger_yaw0 + k * kPi);
      if (std::abs(wrap(yaw - current)) < best_cost) grasp_yaw_rad = yaw, best_cost = std::abs(wrap(yaw - current));
    }
    grasp_height_m = std::max(0.012, o.size_m.z() - options.grasp_depth_m);
    return pose(X_BO.translation() + Eigen::Vector3d(0, 0, grasp_height_m), grasp_yaw_rad);
  }

  /// For an object that can be grasped at any yaw: the base axis along which the open fingers
  /// (and, next to taller neighbours, the hand) keep the most clearance from other objects.
  int freest_axis(const Simulation& sim, const PlacedObject& target) const {
    const Eigen::Vector3d c = sim.object_pose(target.name).translation();
    double best_gap = -1e9;
    int best = 0;
    for (int axis = 0; axis < 2; ++axis) {
      double gap = 1e9;
      for (const auto& o : sim.scene().objects) {
        if (o.name == target.name || o.shape == "area") continue;
        const Eigen::Vector3d d = sim.object_pose(o.name).translation() - c;
        const double along = std::abs(d(axis)) - 0.5 * o.size_m(axis),
                     across = std::abs(d(1 - axis)) - 0.5 * o.size_m(1 - axis);
        gap = std::min(gap, std::max(along - 0.05, across - 0.02));  // open fingers and pads
        if (o.size_m.z() > target.size_m.z()) gap = std::min(gap, std::max(along - 0.11, across - 0.035));  // the hand
      }
      if (gap > best_gap) best_gap = gap, best = axis;
    }
    return best;
  }

  /// The TCP height above which the open fingers clear every object near (x, y).
  double clear_height(const Simulation& sim, const Eigen::Vector2d& xy, const std::string& skip) const {
    double z = 0.0;
    for (const auto& o : sim.scene().objects) {
      if (o.name == skip || o.shape == "area") continue;
      const Eigen::Vector3d p = sim.object_pose(o.name).translation();
      // 5 cm: the finger capsules reach 1.1 cm below the TCP, and the reacher keeps 1 cm padding
      // from voxels 1 cm wide.
      if ((p.head<2>() - xy).norm() < 0.16) z = std::max(z, p.z() + o.size_m.z() + 0.05);
    }
    return z;
  }

  /// The TCP height while carrying: the held object's base clears every other object.
  double carry_height(const Simulation& sim) const {
    double tallest = 0.0;
    for (const auto& o : sim.scene().objects) {
      if (o.name != picks[index].object && o.shape != "area") {
        tallest = std::max(tallest, sim.object_pose(o.name).translation().z() + o.size_m.z());
      }
    }
    return tallest + options.carry_clearance_m + grasp_height_m;
  }

  Eigen::Isometry3d place_pose(const Simulation& sim, double z_tcp) const {
    const Pick& p = picks[index];
    Eigen::Vector2d centre;
    double top = 0.0;
    support_of(sim, p, centre, top);
    const Eigen::Vector2d xy = centre + p.offset_m;
    return pose(Eigen::Vector3d(xy.x(), xy.y(), z_tcp), grasp_yaw_rad);
  }

  double place_height(const Simulation& sim) const {
    Eigen::Vector2d centre;
    double top = 0.0;
    support_of(sim, picks[index], centre, top);
    return top + grasp_height_m + options.release_drop_m;
  }

  /// Whether the open gripper is already above the grasp `X` and below the pre-grasp `X_pre`
  /// (within 2 cm of its axis and 0.35 rad of its yaw), so that the approach is the straight
  /// descent: where a policy handing over near the object stands.
  bool in_grasp_column(const Simulation& sim, const RobotState& s, const Eigen::Isometry3d& X,
                       const Eigen::Isometry3d& X_pre) const {
    const Eigen::Vector3d p = s.X_BE.translation();
    return sim.gripper_target_m() > 0.5 * robot.gripper_max_width_m() &&
           (p.head<2>() - X.translation().head<2>()).norm() < 0.02 && p.z() > X.translation().z() - 0.01 &&
           p.z() < X_pre.translation().z() + 0.02 &&
           std::abs(wrap(yaw_of(s.X_BE.linear()) - yaw_of(X.linear()))) < 0.35;
  }

  PolicyCommand next(const Observation& obs, const Simulation& sim) {
    PolicyCommand cmd;
    const RobotState& s = obs.robot;
    const double open = robot.gripper_max_width_m();
    auto move = [&](std::optional<Trajectory> t, Phase after) {
      if (!t) {
        phase = Phase::kDone;
        return;
      }
      cmd.trajectory = std::move(t);
      phase = after;
    };
    switch (phase) {
      case Phase::kApproach: {
        const Eigen::Isometry3d X = grasp_pose(sim, s);
        Eigen::Isometry3d X_pre = X;
        X_pre.translation().z() = std::max(X.translation().z() + options.approach_height_m,
                                           clear_height(sim, X.translation().head<2>(), picks[index].object));
        if (in_grasp_column(sim, s, X, X_pre)) {  // already above the grasp: straight down
          move(straight(s, X, 0.0), Phase::kClose);
          break;
        }
        ReachStatus status = ReachStatus::kDirect;
        std::optional<Trajectory> t = reach(sim, s, X_pre, "", 0.0, &status);
        if (!t && status == ReachStatus::kStartInCollision && !backed_off) {
          // Started against an object (a policy handed over there): back off upwards, then reach.
          backed_off = true;
          failure.clear();
          Eigen::Isometry3d X_up = pose(s.X_BE.translation(), yaw_of(s.X_BE.linear()));
          X_up.translation().z() += options.approach_height_m;
          move(straight(s, X_up, 0.0), Phase::kApproach);
          break;
        }
        move(std::move(t), Phase::kDescend);
        break;
      }
      case Phase::kDescend:
        move(straight(s, grasp_pose(sim, s), 0.0), Phase::kClose);
        break;
      case Phase::kClose:
        cmd.gripper_width_m = 0.0;
        wait_until_s = obs.stamp_s + options.close_time_s;
        phase = Phase::kLift;
        break;
      case Phase::kLift: {
        carry_z_m = carry_height(sim);
        Eigen::Isometry3d X = pose(s.X_BE.translation(), grasp_yaw_rad);
        X.translation().z() = carry_z_m;
        move(straight(s, X, 1.0), Phase::kTransfer);
        break;
      }
      case Phase::kTransfer:
        move(reach(sim, s, place_pose(sim, std::max(carry_z_m, place_height(sim) + 0.05)), picks[index].object, 1.0),
             Phase::kLower);
        break;
      case Phase::kLower:
        move(straight(s, place_pose(sim, place_height(sim)), 1.0), Phase::kOpen);
        break;
      case Phase::kOpen:
        cmd.gripper_width_m = open;
        wait_until_s = obs.stamp_s + options.open_time_s;
        phase = Phase::kRetreat;
        break;
      case Phase::kRetreat: {
        Eigen::Isometry3d X = pose(s.X_BE.translation(), grasp_yaw_rad);
        X.translation().z() += options.approach_height_m;
        ++index;
        backed_off = false;
        move(straight(s, X, 0.0), index < picks.size() ? Phase::kApproach : Phase::kDone);
        break;
      }
      case Phase::kDone:
        break;
    }
    return cmd;
  }
};

ScriptedExpert::ScriptedExpert(const RobotModel& robot, const ExpertOptions& options)
    : impl_(std::make_unique<Impl>(robot, options)) {}
ScriptedExpert::~ScriptedExpert() = default;

void ScriptedExpert::reset(const TaskSpec& task, const Simulation& sim) {
  Impl& s = *impl_;
  s.task = task;
  s.picks.clear();
  s.index = 0;
  s.phase = Phase::kApproach;
  s.wait_until_s = -1.0;
  s.failure.clear();
  s.backed_off = false;
  for (const GoalAtom& g : goal_atoms(task)) {
    s.picks.push_back({g.object, g.location, g.predicate == "In", Eigen::Vector2d::Zero()});
  }
  // Shorter objects first: the hand then passes over what is already placed.
  std::stable_sort(s.picks.begin(), s.picks.end(), [&](const Pick& a, const Pick& b) {
    return s.placed(sim, a.object).size_m.z() < s.placed(sim, b.object).size_m.z();
  });
  // Objects that share a flat target area go side by side, in a row across the fingers of the
  // last (tallest) box, far enough apart that open fingers along the row miss the neighbour.
  for (std::size_t i = 0; i < s.picks.size(); ++i) {
    std::vector<std::size_t> group;
    for (std::size_t j = 0; j < s.picks.size(); ++j) {
      if (s.picks[j].support == s.picks[i].support) group.push_back(j);
    }
    if (group.size() < 2 || group.front() != i || s.picks[i].inside) continue;
    int row = 1;
    for (auto j : group) {
      const int fingers = short_axis(s.placed(sim, s.picks[j].object));
      if (fingers >= 0) row = 1 - fingers;  // the last box wins
    }
    const double pitch = std::min(0.11, 0.12 / static_cast<double>(group.size() - 1));
    for (std::size_t k = 0; k < group.size(); ++k) {
      s.picks[group[k]].offset_m(row) = (static_cast<double>(k) - 0.5 * static_cast<double>(group.size() - 1)) * pitch;
    }
  }
  // A lone object bound for a flat area that something already stands on goes where there is
  // room, by the rule the policy's place token follows (free_spot_xy): beside what is there.
  for (Pick& p : s.picks) {
    if (p.inside || !p.offset_m.isZero()) continue;
    if (const PlacedObject* area = s.support_area(sim, p)) p.offset_m = s.room_on(sim, *area, p.object);
  }
  // Taking over mid-task (a policy handed over, sim generate --lead-policy): with the first
  // object already held, carry it on from where it is, keeping the grasp the fingers have.
  if (!s.picks.empty() && sim.gripper_target_m() < 0.5 * s.robot.gripper_max_width_m() &&
      sim.gripper_touches(s.picks.front().object)) {
    const RobotState state = sim.robot_state();
    s.grasp_height_m = state.X_BE.translation().z() - sim.object_pose(s.picks.front().object).translation().z();
    s.grasp_yaw_rad = yaw_of(state.X_BE.linear());
    s.carry_z_m = s.carry_height(sim);
    const Eigen::Vector2d to_place =
        s.place_pose(sim, 0.0).translation().head<2>() - state.X_BE.translation().head<2>();
    // Beside the place already: lower onto it; anywhere else: lift, then transfer.
    s.phase = to_place.norm() < 0.03 ? Phase::kLower : Phase::kLift;
  }
}

PolicyCommand ScriptedExpert::act(const Observation& observation, const Simulation& sim) {
  Impl& s = *impl_;
  if (s.phase == Phase::kDone || sim.trajectory_active() || observation.stamp_s < s.wait_until_s) return {};
  return s.next(observation, sim);
}

bool ScriptedExpert::finished() const { return impl_->phase == Phase::kDone; }
std::string ScriptedExpert::failure() const { return impl_->failure; }

std::string ScriptedExpert::status() const {
  const Impl& s = *impl_;
  if (s.phase == Phase::kDone || s.index >= s.picks.size())
    return std::string("done") + (s.failure.empty() ? "" : " (failed)");
  return "pick " + std::to_string(s.index + 1) + "/" + std::to_string(s.picks.size()) + " " + s.picks[s.index].object +
         ": " + phase_name(s.phase);
}

}  // namespace cavla
