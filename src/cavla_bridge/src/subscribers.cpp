#include <algorithm>
#include <cavla_common/logging.hpp>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <thread>

#include <sensor_msgs/msg/CameraInfoPubSubTypes.h>
#include <sensor_msgs/msg/ImagePubSubTypes.h>
#include <sensor_msgs/msg/JointStatePubSubTypes.h>

#include "cavla_bridge/endpoints.hpp"
#include "convert.hpp"
#include "dds.hpp"

namespace cavla {

using steady = std::chrono::steady_clock;

struct StateSubscriber::Impl {
  Participant::Impl* p;
  mutable std::mutex mutex;
  mutable std::condition_variable arrived;
  std::optional<RobotState> latest;
  std::vector<std::string> names;
  steady::time_point received_at;
  std::size_t received = 0;
  TakeAll<sensor_msgs::msg::JointState> listener{[this](const sensor_msgs::msg::JointState& m, const dds::SampleInfo&) {
    try {
      RobotState s = convert::from_msg(m);
      const std::lock_guard<std::mutex> lock(mutex);
      latest = std::move(s);
      names = m.name();
      received_at = steady::now();
      ++received;
    } catch (const BridgeError& e) {
      logger()->warn("joint state dropped: {}", e.what());
    }
    arrived.notify_all();
  }};
  dds::DataReader* reader = nullptr;
  Impl(Participant::Impl& impl, const Topics& t) : p(&impl) {
    reader = impl.reader(impl.topic<sensor_msgs::msg::JointStatePubSubType>(t.joint_states), kStateReader, &listener);
  }
  ~Impl() { p->remove(reader); }
};

StateSubscriber::StateSubscriber(Participant& participant, const Topics& topics)
    : impl_(std::make_unique<Impl>(participant.impl(), topics)) {}
StateSubscriber::~StateSubscriber() = default;

std::optional<RobotState> StateSubscriber::latest() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->latest;
}
std::optional<RobotState> StateSubscriber::latest_arm(const std::vector<std::string>& joint_names,
                                                      const std::vector<std::string>& finger_joint_names) const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  if (!impl_->latest) return std::nullopt;
  return arm_state(*impl_->latest, impl_->names, joint_names, finger_joint_names);
}

RobotState arm_state(const RobotState& state, const std::vector<std::string>& names,
                     const std::vector<std::string>& joint_names, const std::vector<std::string>& finger_joint_names) {
  auto index = [&](const std::string& n) -> std::optional<Eigen::Index> {
    const auto it = std::find(names.begin(), names.end(), n);
    if (it == names.end()) return std::nullopt;
    return static_cast<Eigen::Index>(it - names.begin());
  };
  RobotState arm = state;
  const auto n = static_cast<Eigen::Index>(joint_names.size());
  arm.q.resize(n);
  arm.dq.setZero(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto i = index(joint_names[static_cast<std::size_t>(j)]);
    if (!i || *i >= state.q.size()) {
      throw BridgeError("joint state: no joint '" + joint_names[static_cast<std::size_t>(j)] + "' among " +
                        std::to_string(names.size()) + " names");
    }
    arm.q(j) = state.q(*i);
    if (*i < state.dq.size()) arm.dq(j) = state.dq(*i);
  }
  double width = 0.0;
  bool fingers = false;
  for (const std::string& f : finger_joint_names) {
    const auto i = index(f);
    if (i && *i < state.q.size()) {
      width += state.q(*i);
      fingers = true;
    }
  }
  if (fingers) arm.gripper_width_m = width;
  return arm;
}

std::vector<std::string> StateSubscriber::joint_names() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->names;
}
double StateSubscriber::age_s() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->received == 0) return std::numeric_limits<double>::infinity();
  return std::chrono::duration<double>(steady::now() - impl_->received_at).count();
}
std::size_t StateSubscriber::received() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->received;
}
int StateSubscriber::matched() const { return matched_publications(impl_->reader); }
bool StateSubscriber::wait_for_message(double timeout_s) const {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  const std::size_t seen = impl_->received;
  return impl_->arrived.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                 [&] { return impl_->received > seen; });
}

struct CameraSubscriber::Impl {
  Participant::Impl* p;
  std::string camera;
  mutable std::mutex mutex;
  // The newest few messages of each stream by stamp, as they came: converting is left to
  // latest(), so that the DDS thread only moves a buffer (a 900 KB image at 30 Hz).
  std::map<double, sensor_msgs::msg::Image> colors, depths;
  std::optional<sensor_msgs::msg::CameraInfo> info_msg;
  std::size_t n_color = 0, n_depth = 0;
  static constexpr std::size_t kKeep = 5;

  static void keep(std::map<double, sensor_msgs::msg::Image>& m, sensor_msgs::msg::Image& msg) {
    const double stamp = convert::from_time(msg.header().stamp());
    m[stamp] = std::move(msg);
    while (m.size() > kKeep) m.erase(m.begin());
  }
  TakeAll<sensor_msgs::msg::Image> color_listener{[this](sensor_msgs::msg::Image& m, const dds::SampleInfo&) {
    const std::lock_guard<std::mutex> lock(mutex);
    keep(colors, m);
    ++n_color;
  }};
  TakeAll<sensor_msgs::msg::Image> depth_listener{[this](sensor_msgs::msg::Image& m, const dds::SampleInfo&) {
    const std::lock_guard<std::mutex> lock(mutex);
    keep(depths, m);
    ++n_depth;
  }};
  TakeAll<sensor_msgs::msg::CameraInfo> info_listener{[this](sensor_msgs::msg::CameraInfo& m, const dds::SampleInfo&) {
    const std::lock_guard<std::mutex> lock(mutex);
    info_msg = std::move(m);
  }};
  dds::DataReader *color = nullptr, *depth = nullptr, *info = nullptr;
  Impl(Participant::Impl& impl, std::string name) : p(&impl), camera(std::move(name)) {
    color = impl.reader(impl.topic<sensor_msgs::msg::ImagePubSubType>(Topics::color_image(camera)), kSensorReader,
                        &color_listener);
    depth = impl.reader(impl.topic<sensor_msgs::msg::ImagePubSubType>(Topics::depth_image(camera)), kSensorReader,
                        &depth_listener);
    info = impl.reader(impl.topic<sensor_msgs::msg::CameraInfoPubSubType>(Topics::camera_info(camera)), kSensorReader,
                       &info_listener);
  }
  ~Impl() {
    p->remove(color);
    p->remove(depth);
    p->remove(info);
  }
};

CameraSubscriber::CameraSubscriber(Participant& participant, std::string camera)
    : impl_(std::make_unique<Impl>(participant.impl(), std::move(camera))) {}
CameraSubscriber::~CameraSubscriber() = default;

std::optional<RgbdFrame> CameraSubscriber::latest() const {
  sensor_msgs::msg::Image color, depth;
  double stamp = 0.0;
  {
    const std::lock_guard<std::mutex> lock(impl_->mutex);
    auto it = impl_->depths.rbegin();
    for (; it != impl_->depths.rend(); ++it) {
      if (impl_->colors.count(it->first)) break;
    }
    if (it == impl_->depths.rend()) return std::nullopt;
    stamp = it->first;
    color = impl_->colors.at(stamp);
    depth = it->second;
  }
  RgbdFrame f;
  f.stamp_s = stamp;
  f.camera = impl_->camera;
  try {
    f.rgb = convert::rgb_from_msg(color);
    f.depth = convert::depth_from_msg(depth);
  } catch (const BridgeError& e) {
    logger()->warn("camera '{}': frame at {} s dropped: {}", impl_->camera, stamp, e.what());
    return std::nullopt;
  }
  return f;
}
std::optional<CameraModel> CameraSubscriber::camera_model() const {
  std::optional<sensor_msgs::msg::CameraInfo> info;
  {
    const std::lock_guard<std::mutex> lock(impl_->mutex);
    info = impl_->info_msg;
  }
  if (!info) return std::nullopt;
  try {
    return convert::from_msg(*info, impl_->camera);
  } catch (const BridgeError& e) {
    logger()->warn("camera '{}': camera info dropped: {}", impl_->camera, e.what());
    return std::nullopt;
  }
}
std::size_t CameraSubscriber::received_color() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->n_color;
}
std::size_t CameraSubscriber::received_depth() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->n_depth;
}

const char* to_string(SendStatus s) {
  switch (s) {
    case SendStatus::kSent:
      return "sent";
    case SendStatus::kHeldStaleState:
      return "held_stale_state";
    case SendStatus::kHeldNoState:
      return "held_no_state";
    case SendStatus::kNoController:
      return "no_controller";
    case SendStatus::kHeldByCaller:
      return "held_by_caller";
  }
  return "?";
}

struct PolicyLink::Impl {
  double deadline_s;
  StateSubscriber state;
  TrajectoryPublisher trajectories;
  GripperPublisher gripper;
  std::string reason;
  SendStatus last = SendStatus::kSent;
  Impl(Participant& p, double deadline, const Topics& t)
      : deadline_s(deadline),
        state(p, t),
        trajectories(p, t, WriteMode::kBackground),
        gripper(p, t, WriteMode::kBackground) {}

  /// The watchdog: kSent when commands may go out, else publishes a hold and says why.
  SendStatus gate() {
    SendStatus s = SendStatus::kSent;
    if (trajectories.matched() == 0) {
      s = SendStatus::kNoController;
      reason = "no controller subscribes to the joint trajectory topic";
    } else if (state.received() == 0) {
      s = SendStatus::kHeldNoState;
      reason = "no robot state received yet";
    } else if (const double age = state.age_s(); age > deadline_s) {
      s = SendStatus::kHeldStaleState;
      reason = "robot state is " + std::to_string(static_cast<int>(age * 1e3)) + " ms old (deadline " +
               std::to_string(static_cast<int>(deadline_s * 1e3)) + " ms)";
    } else {
      reason.clear();
    }
    if (s != last) {  // log transitions, not every step
      if (s == SendStatus::kSent)
        logger()->info("policy link: sending again (robot state is fresh)");
      else
        logger()->warn("policy link: holding: {}", reason);
    }
    last = s;
    if (s == SendStatus::kHeldNoState || s == SendStatus::kHeldStaleState) {
      trajectories.publish_hold(state.joint_names());
    }
    return s;
  }
};

PolicyLink::PolicyLink(Participant& participant, double deadline_s, const Topics& topics) {
  if (!(deadline_s > 0.0) || !std::isfinite(deadline_s)) {
    throw BridgeError("policy link deadline must be > 0 s, got " + std::to_string(deadline_s));
  }
  impl_ = std::make_unique<Impl>(participant, deadline_s, topics);
}
PolicyLink::~PolicyLink() = default;

SendStatus PolicyLink::send(const Trajectory& trajectory, int stride, double stamp_s) {
  const SendStatus s = impl_->gate();
  if (s == SendStatus::kSent) impl_->trajectories.publish(trajectory, stride, stamp_s);
  return s;
}

SendStatus PolicyLink::send_gripper(double width_m, double max_effort_n) {
  const SendStatus s = impl_->gate();
  if (s == SendStatus::kSent) impl_->gripper.publish(width_m, max_effort_n);
  return s;
}

SendStatus PolicyLink::hold(const std::vector<std::string>& joint_names, const std::string& reason) {
  if (impl_->trajectories.matched() == 0) {
    impl_->reason = "no controller subscribes to the joint trajectory topic";
    return impl_->last = SendStatus::kNoController;
  }
  if (impl_->last != SendStatus::kHeldByCaller || impl_->reason != reason)
    logger()->warn("policy link: holding: {}", reason);
  impl_->trajectories.publish_hold(joint_names);
  impl_->reason = reason;
  return impl_->last = SendStatus::kHeldByCaller;
}

const StateSubscriber& PolicyLink::state() const { return impl_->state; }
const std::string& PolicyLink::last_reason() const { return impl_->reason; }
double PolicyLink::deadline_s() const { return impl_->deadline_s; }
std::size_t PolicyLink::superseded() const { return impl_->trajectories.superseded() + impl_->gripper.superseded(); }

}  // namespace cavla
