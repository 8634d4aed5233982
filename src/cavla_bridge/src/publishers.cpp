#include <algorithm>
#include <atomic>
#include <cavla_common/logging.hpp>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>

#include <control_msgs/msg/GripperCommandPubSubTypes.h>
#include <sensor_msgs/msg/CameraInfoPubSubTypes.h>
#include <sensor_msgs/msg/ImagePubSubTypes.h>
#include <sensor_msgs/msg/JointStatePubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>
#include <trajectory_msgs/msg/MultiDOFJointTrajectoryPubSubTypes.h>

#include "cavla_bridge/endpoints.hpp"
#include "convert.hpp"
#include "dds.hpp"

namespace cavla {

namespace {

/// How long a writer being deleted waits for its readers to acknowledge what it wrote (s).
constexpr double kAckTimeoutS = 0.5;

/// A writer that the owning class deletes with itself. It counts its matches from the listener:
/// get_publication_matched_status() takes the writer's mutex, which sends to a reader whose
/// process died can hold for seconds (docs/ARCHITECTURE.md).
struct Writer : dds::DataWriterListener {
  Participant::Impl* p = nullptr;
  std::atomic<int> matched{0};
  dds::DataWriter* w = nullptr;
  Writer(Participant::Impl& impl, dds::Topic* topic, const char* profile)
      : p(&impl), w(impl.writer(topic, profile, this)) {}
  ~Writer() override {
    w->set_listener(nullptr);
    // The last message written (a shutdown's hold) may still be on its way: a reader that hears
    // of the writer's removal first (discovery has a channel of its own) drops it. With a
    // training on the two cores, TrajectoryPublisher.InTheBackground... lost its queued
    // trajectory in 5 of 20 runs so, and in 0 of 20 with this wait (bounded: a reader may die).
    if (matched > 0) w->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(kAckTimeoutS));
    p->remove(w);
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  void on_publication_matched(dds::DataWriter*, const dds::PublicationMatchedStatus& s) override {
    matched = s.current_count;
  }
  template <class Msg>
  void write(Msg& msg, const char* what) {
    if (!w->write(&msg)) {
      throw BridgeError(std::string("could not publish ") + what + " on '" + w->get_topic()->get_name() + "'");
    }
  }
};

/// WriteMode::kBackground: one thread writes the queued messages, in order, at most one per
/// writer (a newer one replaces it). Write failures are logged: the caller has moved on.
class Sender {
 public:
  Sender() : thread_([this] { run(); }) {}
  ~Sender() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;  // run() empties the queue first
    }
    changed_.notify_all();
    thread_.join();
  }
  Sender(const Sender&) = delete;
  Sender& operator=(const Sender&) = delete;

  /// Queues `write` (which writes one message with `writer`) in place of a queued one of `writer`.
  void post(const Writer* writer, std::function<void()> write) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      const auto same = std::find_if(queue_.begin(), queue_.end(), [&](const auto& q) { return q.first == writer; });
      if (same != queue_.end()) {
        queue_.erase(same);
        ++superseded_;
        if (!warned_) logger()->warn("bridge: a command was replaced before it was written (a write is blocked)");
        warned_ = true;
      }
      queue_.emplace_back(writer, std::move(write));
    }
    changed_.notify_all();
  }
  std::size_t superseded() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return superseded_;
  }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      changed_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopped, all written
      std::function<void()> write = std::move(queue_.front().second);
      queue_.pop_front();
      lock.unlock();
      try {
        write();
        lock.lock();
        warned_ = false;  // warn again at the next stall
      } catch (const BridgeError& e) {
        logger()->warn("bridge: {}", e.what());
        lock.lock();
      }
    }
  }

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::pair<const Writer*, std::function<void()>>> queue_;
  std::size_t superseded_ = 0;
  bool warned_ = false;
  bool stop_ = false;
  std::thread thread_;  // last: it starts once the rest is constructed
};

/// Writes `msg` with `w` now (no sender) or queues it on `sender`.
template <class Msg>
void write_or_post(Writer& w, Sender* sender, Msg&& msg, const char* what) {
  if (!sender) {
    w.write(msg, what);
    return;
  }
  sender->post(&w, [&w, what, m = std::forward<Msg>(msg)]() mutable { w.write(m, what); });
}

}  // namespace

struct TrajectoryPublisher::Impl {
  Writer joint, cartesian;
  trajectory_msgs::msg::JointTrajectory message;  // reused inline: no allocation once warm
  std::unique_ptr<Sender> sender;                 // last: it stops (and writes its queue) first
  Impl(Participant::Impl& p, const Topics& t, WriteMode mode)
      : joint(p, p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(t.joint_trajectory), kCommandWriter),
        cartesian(p, p.topic<trajectory_msgs::msg::MultiDOFJointTrajectoryPubSubType>(t.cartesian_trajectory),
                  kCommandWriter),
        sender(mode == WriteMode::kBackground ? std::make_unique<Sender>() : nullptr) {}
};

TrajectoryPublisher::TrajectoryPublisher(Participant& participant, const Topics& topics, WriteMode mode)
    : impl_(std::make_unique<Impl>(participant.impl(), topics, mode)) {}
TrajectoryPublisher::~TrajectoryPublisher() = default;

void TrajectoryPublisher::publish(const Trajectory& trajectory, int stride, double stamp_s) {
  if (trajectory.joint_names.empty()) throw BridgeError("cannot publish a joint trajectory without joint names");
  if (!impl_->sender) {
    convert::fill_msg(trajectory, stride, stamp_s, impl_->message);
    impl_->joint.write(impl_->message, "a joint trajectory");
    return;
  }
  trajectory_msgs::msg::JointTrajectory msg;  // the queue owns it
  convert::fill_msg(trajectory, stride, stamp_s, msg);
  write_or_post(impl_->joint, impl_->sender.get(), std::move(msg), "a joint trajectory");
}

void TrajectoryPublisher::publish_cartesian(const Trajectory& trajectory, int stride, const std::string& frame) {
  write_or_post(impl_->cartesian, impl_->sender.get(), convert::to_cartesian_msg(trajectory, stride, frame),
                "a Cartesian trajectory");
}

void TrajectoryPublisher::publish_hold(const std::vector<std::string>& joint_names) {
  trajectory_msgs::msg::JointTrajectory msg;
  msg.joint_names(joint_names);
  write_or_post(impl_->joint, impl_->sender.get(), std::move(msg), "a hold");
}

int TrajectoryPublisher::matched() const { return impl_->joint.matched; }
std::size_t TrajectoryPublisher::superseded() const { return impl_->sender ? impl_->sender->superseded() : 0; }

bool TrajectoryPublisher::wait_for_subscribers(int n, double timeout_s) const {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (matched() < n) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

struct GripperPublisher::Impl {
  Writer w;
  std::unique_ptr<Sender> sender;  // last: it stops (and writes its queue) first
  Impl(Participant::Impl& p, const Topics& t, WriteMode mode)
      : w(p, p.topic<control_msgs::msg::GripperCommandPubSubType>(t.gripper_command), kCommandWriter),
        sender(mode == WriteMode::kBackground ? std::make_unique<Sender>() : nullptr) {}
};

GripperPublisher::GripperPublisher(Participant& participant, const Topics& topics, WriteMode mode)
    : impl_(std::make_unique<Impl>(participant.impl(), topics, mode)) {}
GripperPublisher::~GripperPublisher() = default;

void GripperPublisher::publish(double width_m, double max_effort_n) {
  if (!std::isfinite(width_m) || width_m < 0.0 || !std::isfinite(max_effort_n) || max_effort_n < 0.0) {
    throw BridgeError("gripper command: width " + std::to_string(width_m) + " m and effort " +
                      std::to_string(max_effort_n) + " N must be finite and >= 0");
  }
  control_msgs::msg::GripperCommand msg;
  msg.position(width_m);
  msg.max_effort(max_effort_n);
  write_or_post(impl_->w, impl_->sender.get(), std::move(msg), "a gripper command");
}

int GripperPublisher::matched() const { return impl_->w.matched; }
std::size_t GripperPublisher::superseded() const { return impl_->sender ? impl_->sender->superseded() : 0; }

struct StatePublisher::Impl {
  Writer w;
  std::vector<std::string> names;
  Impl(Participant::Impl& p, const Topics& t, std::vector<std::string> n)
      : w(p, p.topic<sensor_msgs::msg::JointStatePubSubType>(t.joint_states), kStateWriter), names(std::move(n)) {}
};

StatePublisher::StatePublisher(Participant& participant, std::vector<std::string> joint_names, const Topics& topics)
    : impl_(std::make_unique<Impl>(participant.impl(), topics, std::move(joint_names))) {}
StatePublisher::~StatePublisher() = default;

void StatePublisher::publish(const RobotState& state) {
  auto msg = convert::to_msg(state, impl_->names);
  impl_->w.write(msg, "a joint state");
}

int StatePublisher::matched() const { return impl_->w.matched; }

struct CameraPublisher::Impl {
  Writer color, depth, info;
  DepthEncoding encoding;
  Impl(Participant::Impl& p, const std::string& camera, DepthEncoding e)
      : color(p, p.topic<sensor_msgs::msg::ImagePubSubType>(Topics::color_image(camera)), kSensorWriter),
        depth(p, p.topic<sensor_msgs::msg::ImagePubSubType>(Topics::depth_image(camera)), kSensorWriter),
        info(p, p.topic<sensor_msgs::msg::CameraInfoPubSubType>(Topics::camera_info(camera)), kSensorWriter),
        encoding(e) {}
};

CameraPublisher::CameraPublisher(Participant& participant, std::string camera, DepthEncoding depth)
    : impl_(std::make_unique<Impl>(participant.impl(), camera, depth)) {}
CameraPublisher::~CameraPublisher() = default;

void CameraPublisher::publish(const RgbdFrame& frame, const CameraModel& camera) {
  auto info = convert::to_msg(camera, frame.stamp_s);
  impl_->info.write(info, "camera info");
  auto color = convert::color_msg(frame);
  impl_->color.write(color, "a colour image");
  auto depth = convert::depth_msg(frame, impl_->encoding);
  impl_->depth.write(depth, "a depth image");
}

}  // namespace cavla
