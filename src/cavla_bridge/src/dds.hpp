#pragma once
// Private: the Fast DDS side of Participant, shared by the bridge's publishers and subscribers.

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "cavla_bridge/participant.hpp"

namespace cavla {

namespace dds = eprosima::fastdds::dds;

// The QoS profiles of configs/dds/profiles.xml.
inline constexpr const char* kCommandWriter = "cavla_command_writer";
inline constexpr const char* kCommandReader = "cavla_command_reader";
inline constexpr const char* kStateWriter = "cavla_state_writer";
inline constexpr const char* kStateReader = "cavla_state_reader";
inline constexpr const char* kSensorWriter = "cavla_sensor_writer";
inline constexpr const char* kSensorReader = "cavla_sensor_reader";

struct Participant::Impl : public dds::DomainParticipantListener {
  BridgeOptions options;
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  mutable std::mutex mutex;
  std::map<std::string, dds::Topic*> topics;  // by DDS name
  std::vector<DiscoveredEndpoint> discovered;

  /// The topic `ros_topic` of message type T (a fastddsgen PubSubType), created once.
  template <class PubSubType>
  dds::Topic* topic(const std::string& ros_topic) {
    dds::TypeSupport type(new PubSubType());
    type.register_type(participant);  // a repeated registration of the same type is accepted
    return topic_of(dds_topic(ros_topic), type.get_type_name());
  }
  dds::Topic* topic_of(const std::string& dds_name, const std::string& type_name);
  dds::DataWriter* writer(dds::Topic* topic, const char* profile, dds::DataWriterListener* listener = nullptr);
  dds::DataReader* reader(dds::Topic* topic, const char* profile, dds::DataReaderListener* listener);
  void remove(dds::DataWriter* w);
  void remove(dds::DataReader* r);

  void on_publisher_discovery(dds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;
  void on_subscriber_discovery(dds::DomainParticipant*, eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override;
};

/// A reader listener that takes every sample of type Msg and hands it to a callback, which may
/// move from it.
template <class Msg>
class TakeAll : public dds::DataReaderListener {
 public:
  explicit TakeAll(std::function<void(Msg&, const dds::SampleInfo&)> on_sample) : on_sample_(std::move(on_sample)) {}
  void on_data_available(dds::DataReader* reader) override {
    Msg msg;
    dds::SampleInfo info;
    while (reader->take_next_sample(&msg, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) on_sample_(msg, info);
    }
  }

 private:
  std::function<void(Msg&, const dds::SampleInfo&)> on_sample_;
};

int matched_subscriptions(dds::DataWriter* w);
int matched_publications(dds::DataReader* r);

}  // namespace cavla
