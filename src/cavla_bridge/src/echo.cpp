#include <chrono>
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

struct TopicEcho::Impl {
  Participant::Impl* p = nullptr;
  std::string type;
  std::unique_ptr<dds::DataReaderListener> listener;
  dds::DataReader* reader = nullptr;
  ~Impl() {
    if (p) p->remove(reader);
  }

  template <class PubSub, class Msg>
  bool try_type(const std::string& ros_topic, const std::string& dds_name, const LineCallback& on_line,
                const char* profile) {
    if (type != PubSub().getName()) return false;
    listener = std::make_unique<TakeAll<Msg>>([on_line, dds_name, t = type](const Msg& m, const dds::SampleInfo&) {
      nlohmann::json j = {{"topic", dds_name}, {"type", t}, {"message", convert::to_json(m)}};
      on_line(j.dump());
    });
    reader = p->reader(p->topic<PubSub>(ros_topic), profile, listener.get());
    return true;
  }
};

TopicEcho::TopicEcho(Participant& participant, const std::string& ros_topic, LineCallback on_line,
                     double discovery_timeout_s)
    : impl_(std::make_unique<Impl>()) {
  impl_->p = &participant.impl();
  const std::string name = dds_topic(ros_topic);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(discovery_timeout_s);
  while (impl_->type.empty()) {
    for (const DiscoveredEndpoint& e : participant.discovered()) {
      if (e.writer && e.topic == name) impl_->type = e.type;
    }
    if (!impl_->type.empty()) break;
    if (std::chrono::steady_clock::now() > end) {
      throw BridgeError("no writer of '" + name + "' appeared within " + std::to_string(discovery_timeout_s) +
                        " s on domain " + std::to_string(participant.options().domain_id));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  using namespace trajectory_msgs::msg;
  using namespace sensor_msgs::msg;
  auto& i = *impl_;
  const bool known = i.try_type<JointTrajectoryPubSubType, JointTrajectory>(ros_topic, name, on_line, kCommandReader) ||
                     i.try_type<MultiDOFJointTrajectoryPubSubType, MultiDOFJointTrajectory>(ros_topic, name, on_line,
                                                                                            kCommandReader) ||
                     i.try_type<control_msgs::msg::GripperCommandPubSubType, control_msgs::msg::GripperCommand>(
                         ros_topic, name, on_line, kCommandReader) ||
                     i.try_type<JointStatePubSubType, JointState>(ros_topic, name, on_line, kStateReader) ||
                     i.try_type<ImagePubSubType, sensor_msgs::msg::Image>(ros_topic, name, on_line, kSensorReader) ||
                     i.try_type<CameraInfoPubSubType, CameraInfo>(ros_topic, name, on_line, kSensorReader);
  if (!known) throw BridgeError("topic '" + name + "' has type " + i.type + ", which the bridge does not read");
}

TopicEcho::~TopicEcho() = default;
const std::string& TopicEcho::type_name() const { return impl_->type; }

}  // namespace cavla
