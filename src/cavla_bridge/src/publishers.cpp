#include <chrono>
#include <cmath>
#include <thread>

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

/// A writer that the owning class deletes with itself.
struct Writer {
  Participant::Impl* p = nullptr;
  dds::DataWriter* w = nullptr;
  Writer(Participant::Impl& impl, dds::Topic* topic, const char* profile) : p(&impl), w(impl.writer(topic, profile)) {}
  ~Writer() { p->remove(w); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  template <class Msg>
  void write(Msg& msg, const char* what) {
    if (!w->write(&msg)) {
      throw BridgeError(std::string("could not publish ") + what + " on '" + w->get_topic()->get_name() + "'");
    }
  }
};

}  // namespace

struct TrajectoryPublisher::Impl {
  Writer joint, cartesian;
  trajectory_msgs::msg::JointTrajectory message;  // reused: no allocation once warm
  Impl(Participant::Impl& p, const Topics& t)
      : joint(p, p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(t.joint_trajectory), kCommandWriter),
        cartesian(p, p.topic<trajectory_msgs::msg::MultiDOFJointTrajectoryPubSubType>(t.cartesian_trajectory),
                  kCommandWriter) {}
};

TrajectoryPublisher::TrajectoryPublisher(Participant& participant, const Topics& topics)
    : impl_(std::make_unique<Impl>(participant.impl(), topics)) {}
TrajectoryPublisher::~TrajectoryPublisher() = default;

void TrajectoryPublisher::publish(const Trajectory& trajectory, int stride, double stamp_s) {
  if (trajectory.joint_names.empty()) throw BridgeError("cannot publish a joint trajectory without joint names");
  convert::fill_msg(trajectory, stride, stamp_s, impl_->message);
  impl_->joint.write(impl_->message, "a joint trajectory");
}

void TrajectoryPublisher::publish_cartesian(const Trajectory& trajectory, int stride, const std::string& frame) {
  auto msg = convert::to_cartesian_msg(trajectory, stride, frame);
  impl_->cartesian.write(msg, "a Cartesian trajectory");
}

void TrajectoryPublisher::publish_hold(const std::vector<std::string>& joint_names) {
  trajectory_msgs::msg::JointTrajectory msg;
  msg.joint_names(joint_names);
  impl_->joint.write(msg, "a hold");
}

int TrajectoryPublisher::matched() const { return matched_subscriptions(impl_->joint.w); }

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
  Impl(Participant::Impl& p, const Topics& t)
      : w(p, p.topic<control_msgs::msg::GripperCommandPubSubType>(t.gripper_command), kCommandWriter) {}
};

GripperPublisher::GripperPublisher(Participant& participant, const Topics& topics)
    : impl_(std::make_unique<Impl>(participant.impl(), topics)) {}
GripperPublisher::~GripperPublisher() = default;

void GripperPublisher::publish(double width_m, double max_effort_n) {
  if (!std::isfinite(width_m) || width_m < 0.0 || !std::isfinite(max_effort_n) || max_effort_n < 0.0) {
    throw BridgeError("gripper command: width " + std::to_string(width_m) + " m and effort " +
                      std::to_string(max_effort_n) + " N must be finite and >= 0");
  }
  control_msgs::msg::GripperCommand msg;
  msg.position(width_m);
  msg.max_effort(max_effort_n);
  impl_->w.write(msg, "a gripper command");
}

int GripperPublisher::matched() const { return matched_subscriptions(impl_->w.w); }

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

int StatePublisher::matched() const { return matched_subscriptions(impl_->w.w); }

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
