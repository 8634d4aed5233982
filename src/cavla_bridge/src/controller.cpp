#include "cavla_bridge/controller.hpp"

#include <cavla_common/interpolation.hpp>
#include <cavla_common/logging.hpp>
#include <cmath>
#include <deque>
#include <map>
#include <mutex>
#include <sstream>

#include <control_msgs/msg/GripperCommandPubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>

#include "cavla_bridge/endpoints.hpp"
#include "convert.hpp"
#include "dds.hpp"

namespace cavla {

const char* to_string(ControllerMode m) {
  switch (m) {
    case ControllerMode::kIdle:
      return "idle";
    case ControllerMode::kTracking:
      return "tracking";
    case ControllerMode::kStopping:
      return "stopping";
    case ControllerMode::kHolding:
      return "holding";
  }
  return "?";
}

void ControllerOptions::validate() const {
  const auto n = static_cast<Eigen::Index>(joint_names.size());
  if (n == 0) throw BridgeError("controller: no joint names");
  auto check = [&](const Eigen::VectorXd& v, const char* what, bool positive) {
    if (v.size() != n) {
      throw BridgeError(std::string("controller: ") + what + " has " + std::to_string(v.size()) + " entries for " +
                        std::to_string(n) + " joints");
    }
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!std::isfinite(v(i)) || (positive && v(i) <= 0.0)) {
        throw BridgeError(std::string("controller: ") + what + " of " + joint_names[static_cast<std::size_t>(i)] +
                          " is " + std::to_string(v(i)));
      }
    }
  };
  check(q_min_rad, "q_min_rad", false);
  check(q_max_rad, "q_max_rad", false);
  check(dq_max_rad_s, "dq_max_rad_s", true);
  check(ddq_max_rad_s2, "ddq_max_rad_s2", true);
  if ((q_max_rad.array() <= q_min_rad.array()).any()) throw BridgeError("controller: q_max_rad must exceed q_min_rad");
  if (!(rate_hz > 0.0)) throw BridgeError("controller: rate_hz must be > 0, got " + std::to_string(rate_hz));
  if (!(deadline_s >= 0.0)) throw BridgeError("controller: deadline_s must be >= 0, got " + std::to_string(deadline_s));
  if (max_points == 0) throw BridgeError("controller: max_points must be >= 1");
}

namespace {

constexpr double kVelocitySlack = 1.02;  // 2 %: sampled splines touch their limit
constexpr double kAccelerationSlack = 1.05;
/// A stamp further ahead of the controller's clock than this (s) is refused: another clock.
constexpr double kMaxStampAheadS = 1.0;
/// A stamped trajectory joins the running setpoint over at least this long (s).
constexpr double kMinJoinS = 0.02;

std::string joint_list(const std::vector<std::string>& names) {
  std::string s = "[";
  for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + names[i];
  return s + "]";
}

/// A quintic from (p0, v0, a0) to (p1, v1, a1) over T, per joint.
struct Quintic {
  Eigen::VectorXd p0, v0, a0, p1, v1, a1;
  double T = 0.0;
  Quintic() = default;
  Quintic(Eigen::VectorXd p0_, Eigen::VectorXd v0_, Eigen::VectorXd a0_, Eigen::VectorXd p1_, Eigen::VectorXd v1_,
          Eigen::VectorXd a1_, double duration)
      : p0(std::move(p0_)),
        v0(std::move(v0_)),
        a0(std::move(a0_)),
        p1(std::move(p1_)),
        v1(std::move(v1_)),
        a1(std::move(a1_)),
        T(duration) {}
  void eval(double t, Eigen::VectorXd& q, Eigen::VectorXd& dq, Eigen::VectorXd& ddq) const {
    t = std::clamp(t, 0.0, T);
    q.resize(p0.size());
    dq.resize(p0.size());
    ddq.resize(p0.size());
    for (Eigen::Index i = 0; i < p0.size(); ++i) {
      quintic_hermite(p0(i), v0(i), a0(i), p1(i), v1(i), a1(i), T, t, q(i), dq(i), ddq(i));
    }
  }
};

/// For each name of a message, the index of that joint in the controller's order (the names
/// were checked to be the same set).
std::vector<std::size_t> joint_order(const std::vector<std::string>& message, const std::vector<std::string>& ours) {
  std::vector<std::size_t> out(message.size());
  for (std::size_t i = 0; i < message.size(); ++i) {
    out[i] = static_cast<std::size_t>(std::find(ours.begin(), ours.end(), message[i]) - ours.begin());
  }
  return out;
}

}  // namespace

std::optional<std::string> check_joint_trajectory(const std::vector<std::string>& joint_names,
                                                  const std::vector<JointTrajectoryPoint>& points,
                                                  const ControllerOptions& o) {
  const std::size_t n = o.joint_names.size();
  if (points.size() > o.max_points) {
    return std::to_string(points.size()) + " points exceed the bound of " + std::to_string(o.max_points);
  }
  if (joint_names.size() != n || std::multiset<std::string>(joint_names.begin(), joint_names.end()) !=
                                     std::multiset<std::string>(o.joint_names.begin(), o.joint_names.end())) {
    return "joint names " + joint_list(joint_names) + " do not match the controller's " + joint_list(o.joint_names);
  }
  const std::vector<std::size_t> to_ours = joint_order(joint_names, o.joint_names);

  double previous_t = -1.0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const JointTrajectoryPoint& p = points[k];
    const std::string at = "point " + std::to_string(k) + ": ";
    if (p.positions.size() != n) {
      return at + std::to_string(p.positions.size()) + " positions for " + std::to_string(n) + " joints";
    }
    if (!p.velocities.empty() && p.velocities.size() != n) {
      return at + std::to_string(p.velocities.size()) + " velocities for " + std::to_string(n) + " joints";
    }
    if (!p.accelerations.empty() && p.accelerations.size() != n) {
      return at + std::to_string(p.accelerations.size()) + " accelerations for " + std::to_string(n) + " joints";
    }
    if (!std::isfinite(p.time_from_start_s) || p.time_from_start_s < 0.0) {
      return at + "time_from_start " + std::to_string(p.time_from_start_s) + " s is not finite and >= 0";
    }
    if (p.time_from_start_s <= previous_t) {
      return at + "time_from_start " + std::to_string(p.time_from_start_s) + " s does not increase (previous " +
             std::to_string(previous_t) + " s)";
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = to_ours[i];
      const std::string& name = o.joint_names[j];
      const auto ji = static_cast<Eigen::Index>(j);
      const double q = p.positions[i];
      if (!std::isfinite(q)) return at + "position of " + name + " is " + std::to_string(q);
      if (q < o.q_min_rad(ji) || q > o.q_max_rad(ji)) {
        return at + "position of " + name + " " + std::to_string(q) + " rad is outside [" +
               std::to_string(o.q_min_rad(ji)) + ", " + std::to_string(o.q_max_rad(ji)) + "]";
      }
      if (!p.velocities.empty()) {
        const double v = p.velocities[i];
        if (!std::isfinite(v)) return at + "velocity of " + name + " is " + std::to_string(v);
        if (std::abs(v) > kVelocitySlack * o.dq_max_rad_s(ji)) {
          return at + "velocity of " + name + " " + std::to_string(v) + " rad/s exceeds the limit " +
                 std::to_string(o.dq_max_rad_s(ji));
        }
      }
      if (!p.accelerations.empty()) {
        const double a = p.accelerations[i];
        if (!std::isfinite(a)) return at + "acceleration of " + name + " is " + std::to_string(a);
        if (std::abs(a) > kAccelerationSlack * o.ddq_max_rad_s2(ji)) {
          return at + "acceleration of " + name + " " + std::to_string(a) + " rad/s^2 exceeds the limit " +
                 std::to_string(o.ddq_max_rad_s2(ji));
        }
      }
      if (k > 0) {  // the mean speed between points, for trajectories without velocities
        const double v = (q - points[k - 1].positions[i]) / (p.time_from_start_s - previous_t);
        if (std::abs(v) > kVelocitySlack * o.dq_max_rad_s(ji)) {
          return at + "mean velocity of " + name + " since the previous point " + std::to_string(v) +
                 " rad/s exceeds the limit " + std::to_string(o.dq_max_rad_s(ji));
        }
      }
    }
    previous_t = p.time_from_start_s;
  }
  return std::nullopt;
}

struct ControllerEndpoint::Impl {
  ControllerOptions o;
  Participant::Impl* p;
  std::size_t n;

  // Filled by DDS threads, consumed by update().
  std::mutex inbox_mutex;
  std::deque<trajectory_msgs::msg::JointTrajectory> inbox;
  std::optional<double> gripper_inbox;

  // Owned by update()'s thread (read under state_mutex by the getters).
  mutable std::mutex state_mutex;
  ControllerMode mode = ControllerMode::kIdle;
  Eigen::VectorXd q, dq, ddq;
  std::vector<Quintic> segments;  // of the active trajectory or the stop
  std::vector<double> segment_start_s;
  double last_receipt_s = 0.0, now_s = 0.0;
  bool started = false;
  std::optional<double> gripper;
  std::vector<ControllerEvent> events;
  std::size_t accepted = 0, refused = 0;

  TakeAll<trajectory_msgs::msg::JointTrajectory> trajectory_listener{
      [this](trajectory_msgs::msg::JointTrajectory& m, const dds::SampleInfo&) {
        const std::lock_guard<std::mutex> lock(inbox_mutex);
        inbox.push_back(std::move(m));
        while (inbox.size() > 10) inbox.pop_front();  // keep-last 10, as the QoS
      }};
  TakeAll<control_msgs::msg::GripperCommand> gripper_listener{
      [this](const control_msgs::msg::GripperCommand& m, const dds::SampleInfo&) {
        const std::lock_guard<std::mutex> lock(inbox_mutex);
        gripper_inbox = m.position();
      }};
  dds::DataReader* trajectory_reader = nullptr;
  dds::DataReader* gripper_reader = nullptr;
  std::unique_ptr<StatePublisher> state_publisher;

  void event(const std::string& what, const std::string& cause) {
    events.push_back({now_s, what, cause});
    if (what == "refused" || what == "stale")
      logger()->warn("controller: {}: {}", what, cause);
    else
      logger()->info("controller: {}: {}", what, cause);
  }

  void hold_here(const std::string& cause) {
    dq.setZero();
    ddq.setZero();
    segments.clear();
    segment_start_s.clear();
    mode = ControllerMode::kHolding;
    event("holding", cause);
  }

  /// Decelerates from the current setpoint to rest within the acceleration limits, then holds.
  void stop(const std::string& cause) {
    if (dq.cwiseAbs().maxCoeff() < 1e-9 && ddq.cwiseAbs().maxCoeff() < 1e-9) {
      hold_here(cause);
      return;
    }
    // Shortest quintic to rest (qf = q + dq T / 2 + ddq T^2 / 12) whose peak acceleration and
    // velocity stay within the limits, found by lengthening T.
    double T = 1e-3;
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(n); ++i) {
      T = std::max(T, 1.5 * std::abs(dq(i)) / o.ddq_max_rad_s2(i));
    }
    Quintic brake;
    for (int attempt = 0; attempt < 60; ++attempt, T *= 1.15) {
      const Eigen::VectorXd qf = q + dq * (T / 2.0) + ddq * (T * T / 12.0);
      brake = Quintic(q, dq, ddq, qf, Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n)),
                      Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n)), T);
      bool ok = true;
      Eigen::VectorXd a, b, c;
      for (int k = 0; k <= 50 && ok; ++k) {
        brake.eval(T * k / 50.0, a, b, c);
        ok = (c.cwiseAbs().array() <= o.ddq_max_rad_s2.array() * 1.0001).all() &&
             (b.cwiseAbs().array() <= o.dq_max_rad_s.array().max(dq.cwiseAbs().array()) * 1.0001).all();
      }
      if (ok) break;
    }
    segments = {brake};
    segment_start_s = {now_s};
    mode = ControllerMode::kStopping;
    std::ostringstream why;
    why << cause << "; stopping within " << static_cast<int>(T * 1e3) << " ms";
    event("stopping", why.str());
  }

  void take(trajectory_msgs::msg::JointTrajectory& msg) {
    last_receipt_s = now_s;
    if (msg.points().empty()) {  // ROS's "stop and hold"
      if (mode == ControllerMode::kTracking)
        stop("hold requested (a trajectory without points)");
      else if (mode != ControllerMode::kHolding && mode != ControllerMode::kStopping)
        hold_here("hold requested");
      return;
    }
    const std::vector<std::string> names = msg.joint_names();
    const double stamp_s = convert::from_time(msg.header().stamp());
    const std::vector<JointTrajectoryPoint> points = convert::points_from_msg(std::move(msg));
    auto refuse = [&](const std::string& why) {
      ++refused;
      event("refused", why);
      if (mode == ControllerMode::kTracking) stop("refused trajectory: " + why);
    };
    if (const auto why = check_joint_trajectory(names, points, o)) return refuse(*why);
    // As ROS's joint_trajectory_controller: time_from_start counts from the header's stamp, or
    // from receipt when it is 0. A stamped trajectory is usually planned from the state at its
    // stamp and arrives a policy step later; starting it on receipt instead replays that step's
    // motion backwards within one segment (1,440 rad/s^2 for 0.5 rad/s sent 50 ms late).
    const double origin_s = stamp_s > 0.0 ? stamp_s : now_s;
    if (origin_s > now_s + kMaxStampAheadS) {
      std::ostringstream why;
      why << "its stamp " << stamp_s << " s is " << origin_s - now_s << " s ahead of the controller's clock (" << now_s
          << " s): not the clock of joint_states?";
      return refuse(why.str());
    }
    if (stamp_s > 0.0 && origin_s + points.back().time_from_start_s <= now_s) {
      std::ostringstream why;
      why << "it ended at " << origin_s + points.back().time_from_start_s << " s, before it arrived at " << now_s
          << " s (stamp " << stamp_s << " s)";
      return refuse(why.str());
    }
    // Into the controller's joint order.
    const std::vector<std::size_t> to_ours = joint_order(names, o.joint_names);

    auto vec = [&](const std::vector<double>& v) {
      Eigen::VectorXd out = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
      for (std::size_t i = 0; i < v.size(); ++i) out(static_cast<Eigen::Index>(to_ours[i])) = v[i];
      return out;
    };
    // The point in force now (the last at or before it) must be where the arm's setpoint is.
    std::size_t first = 0;
    while (first < points.size() && origin_s + points[first].time_from_start_s <= now_s + 1e-6) ++first;
    if (first > 0) {
      const double off = (vec(points[first - 1].positions) - q).cwiseAbs().maxCoeff();
      if (off > o.start_tolerance_rad) {
        std::ostringstream why;
        why << "point " << first - 1 << ", in force now, is " << off << " rad from the current position (tolerance "
            << o.start_tolerance_rad << ")";
        return refuse(why.str());
      }
    }
    // From the setpoint to the first point at least kMinJoinS ahead (a stamped trajectory's
    // state now differs from the running one's by what the two plans diverged since the stamp),
    // then point to point.
    if (stamp_s > 0.0) {
      while (first + 1 < points.size() && origin_s + points[first].time_from_start_s < now_s + kMinJoinS) ++first;
    }
    std::vector<Quintic> segs;
    std::vector<double> starts;
    Eigen::VectorXd p0 = q, v0 = dq, a0 = ddq;
    double t0 = now_s;
    for (std::size_t k = first; k < points.size(); ++k) {
      const Eigen::VectorXd p1 = vec(points[k].positions), v1 = vec(points[k].velocities),
                            a1 = vec(points[k].accelerations);
      const double t1 = origin_s + points[k].time_from_start_s;
      segs.emplace_back(p0, v0, a0, p1, v1, a1, t1 - t0);
      starts.push_back(t0);
      p0 = p1;
      v0 = v1;
      a0 = a1;
      t0 = t1;
    }
    ++accepted;
    if (segs.empty()) {  // a single point at t = 0: go there and hold
      q = vec(points.front().positions);
      hold_here("a one-point trajectory");
      return;
    }
    segments = std::move(segs);
    segment_start_s = std::move(starts);
    if (mode != ControllerMode::kTracking) event("tracking", std::to_string(points.size()) + " points");
    mode = ControllerMode::kTracking;
  }

  void advance() {
    if (mode != ControllerMode::kTracking && mode != ControllerMode::kStopping) {
      dq.setZero();
      ddq.setZero();
      return;
    }
    std::size_t k = segments.size() - 1;
    while (k > 0 && now_s < segment_start_s[k]) --k;
    const double t = now_s - segment_start_s[k];
    segments[k].eval(t, q, dq, ddq);
    if (k + 1 == segments.size() && t >= segments[k].T) {
      if (mode == ControllerMode::kStopping || dq.cwiseAbs().maxCoeff() < 1e-6) {
        hold_here(mode == ControllerMode::kStopping ? "at rest" : "the trajectory ended at rest");
      } else {
        stop("the trajectory ended while moving");
        segments.front().eval(0.0, q, dq, ddq);
      }
    }
  }
};

ControllerEndpoint::ControllerEndpoint(Participant& participant, ControllerOptions options,
                                       const Eigen::VectorXd& initial_q, const Topics& topics)
    : impl_(std::make_unique<Impl>()) {
  options.validate();
  if (initial_q.size() != static_cast<Eigen::Index>(options.joint_names.size()) || !initial_q.allFinite()) {
    throw BridgeError("controller: the initial position must have " + std::to_string(options.joint_names.size()) +
                      " finite entries, got " + std::to_string(initial_q.size()));
  }
  Impl& i = *impl_;
  i.o = std::move(options);
  i.p = &participant.impl();
  i.n = i.o.joint_names.size();
  i.q = initial_q;
  i.dq = i.ddq = Eigen::VectorXd::Zero(initial_q.size());
  std::vector<std::string> published = i.o.joint_names;
  published.insert(published.end(), i.o.finger_joint_names.begin(), i.o.finger_joint_names.end());
  i.state_publisher = std::make_unique<StatePublisher>(participant, published, topics);
  i.trajectory_reader =
      i.p->reader(i.p->topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(topics.joint_trajectory), kCommandReader,
                  &i.trajectory_listener);
  i.gripper_reader = i.p->reader(i.p->topic<control_msgs::msg::GripperCommandPubSubType>(topics.gripper_command),
                                 kCommandReader, &i.gripper_listener);
}

ControllerEndpoint::~ControllerEndpoint() {
  impl_->p->remove(impl_->trajectory_reader);
  impl_->p->remove(impl_->gripper_reader);
}

Setpoint ControllerEndpoint::update(double now_s) {
  Impl& i = *impl_;
  std::deque<trajectory_msgs::msg::JointTrajectory> inbox;
  std::optional<double> gripper;
  {
    const std::lock_guard<std::mutex> lock(i.inbox_mutex);
    inbox.swap(i.inbox);
    gripper.swap(i.gripper_inbox);
  }
  const std::lock_guard<std::mutex> lock(i.state_mutex);
  if (i.started && now_s < i.now_s) {
    throw BridgeError("controller: time went backwards (" + std::to_string(now_s) + " s after " +
                      std::to_string(i.now_s) + " s)");
  }
  if (!i.started) i.last_receipt_s = now_s;
  i.started = true;
  i.now_s = now_s;
  i.advance();  // the setpoint at now_s of what was active, before new input replaces it
  for (auto& msg : inbox) i.take(msg);
  if (gripper) {
    if (std::isfinite(*gripper) && *gripper >= 0.0) {
      i.gripper = *gripper;
    } else {
      i.event("refused", "gripper width " + std::to_string(*gripper) + " m");
    }
  }
  if (i.mode == ControllerMode::kTracking && i.o.deadline_s > 0.0 && now_s - i.last_receipt_s > i.o.deadline_s) {
    i.event("stale", "no trajectory for " + std::to_string(static_cast<int>((now_s - i.last_receipt_s) * 1e3)) +
                         " ms (deadline " + std::to_string(static_cast<int>(i.o.deadline_s * 1e3)) + " ms)");
    i.stop("input went stale");
  }
  return {i.q, i.dq, i.ddq, i.mode};
}

void ControllerEndpoint::publish_state(const RobotState& state) {
  const auto fingers = static_cast<Eigen::Index>(impl_->o.finger_joint_names.size());
  if (fingers == 0) return impl_->state_publisher->publish(state);
  RobotState with_fingers = state;
  const Eigen::Index n = state.q.size();
  with_fingers.q.conservativeResize(n + fingers);
  with_fingers.q.tail(fingers).setConstant(state.gripper_width_m / static_cast<double>(fingers));
  if (state.dq.size() == n) {
    with_fingers.dq.conservativeResize(n + fingers);
    with_fingers.dq.tail(fingers).setZero();
  }
  impl_->state_publisher->publish(with_fingers);
}

ControllerMode ControllerEndpoint::mode() const {
  const std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->mode;
}
std::optional<double> ControllerEndpoint::gripper_width_m() const {
  const std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->gripper;
}
std::vector<ControllerEvent> ControllerEndpoint::events() const {
  const std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->events;
}
std::size_t ControllerEndpoint::accepted() const {
  const std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->accepted;
}
std::size_t ControllerEndpoint::refused() const {
  const std::lock_guard<std::mutex> lock(impl_->state_mutex);
  return impl_->refused;
}

}  // namespace cavla
