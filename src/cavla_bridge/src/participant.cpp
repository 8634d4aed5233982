#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastdds/rtps/transport/test_UDPv4TransportDescriptor.h>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>

#include <filesystem>

#include "cavla_bridge/participant.hpp"
#include "dds.hpp"

namespace cavla {

namespace rtps = eprosima::fastdds::rtps;
using eprosima::fastrtps::rtps::ReaderDiscoveryInfo;
using eprosima::fastrtps::rtps::WriterDiscoveryInfo;

const char* to_string(Transport t) {
  switch (t) {
    case Transport::kProfile:
      return "profile";
    case Transport::kSharedMemory:
      return "shm";
    case Transport::kUdp:
      return "udp";
  }
  return "?";
}

Transport transport_from_string(const std::string& s) {
  if (s == "profile") return Transport::kProfile;
  if (s == "shm") return Transport::kSharedMemory;
  if (s == "udp") return Transport::kUdp;
  throw BridgeError("unknown transport '" + s + "' (profile, shm or udp)");
}

std::string dds_topic(const std::string& ros_topic) {
  std::string name = ros_topic;
  while (!name.empty() && name.front() == '/') name.erase(name.begin());
  if (name.empty()) throw BridgeError("empty topic name");
  return "rt/" + name;
}

SecurityFiles SecurityFiles::from_directory(const std::string& dir, const std::string& name) {
  const std::filesystem::path d(dir);
  SecurityFiles f;
  f.identity_ca = (d / "ca_cert.pem").string();
  f.permissions_ca = (d / "ca_cert.pem").string();
  f.certificate = (d / (name + "_cert.pem")).string();
  f.private_key = (d / (name + "_key.pem")).string();
  f.governance = (d / "governance.smime").string();
  f.permissions = (d / (name + "_permissions.smime")).string();
  for (const std::string* p : {&f.identity_ca, &f.certificate, &f.private_key, &f.governance, &f.permissions}) {
    if (!std::filesystem::is_regular_file(*p)) {
      throw BridgeError("DDS security: no file " + *p + " (make it with scripts/make_dds_certs.sh)");
    }
  }
  return f;
}

namespace {

std::mutex profiles_mutex;
std::string profiles_loaded;

void load_profiles(const std::string& path) {
  const std::lock_guard<std::mutex> lock(profiles_mutex);
  if (profiles_loaded == path) return;
  if (!std::filesystem::is_regular_file(path)) throw BridgeError("DDS profiles: no file '" + path + "'");
  // Before any default QoS is read: Fast DDS ignores profiles loaded after that.
  if (dds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(path) != ReturnCode_t::RETCODE_OK) {
    throw BridgeError("DDS profiles: '" + path + "' could not be loaded (see Fast DDS's log above)");
  }
  profiles_loaded = path;
}

void set_transports(dds::DomainParticipantQos& qos, const BridgeOptions& o) {
  auto& t = qos.transport();
  t.use_builtin_transports = false;
  t.user_transports.clear();
  const bool udp_only = o.transport == Transport::kUdp || o.drop_percent.has_value();
  if (!udp_only) {
    auto shm = std::make_shared<rtps::SharedMemTransportDescriptor>();
    shm->segment_size(8 * 1024 * 1024);  // a 640x480 RGB image (900 KB) fits whole
    t.user_transports.push_back(shm);
  }
  if (o.transport == Transport::kSharedMemory && !o.drop_percent) return;
  if (o.drop_percent) {
    const int p = *o.drop_percent;
    if (p < 0 || p > 100) throw BridgeError("drop_percent must be in [0, 100], got " + std::to_string(p));
    auto lossy = std::make_shared<rtps::test_UDPv4TransportDescriptor>();
    lossy->dropDataMessagesPercentage = static_cast<uint8_t>(p);
    lossy->dropDataFragMessagesPercentage = static_cast<uint8_t>(p);
    lossy->dropHeartbeatMessagesPercentage = static_cast<uint8_t>(p);
    lossy->dropAckNackMessagesPercentage = static_cast<uint8_t>(p);
    lossy->sendBufferSize = lossy->receiveBufferSize = 4 * 1024 * 1024;
    t.user_transports.push_back(lossy);
  } else {
    auto udp = std::make_shared<rtps::UDPv4TransportDescriptor>();
    udp->sendBufferSize = udp->receiveBufferSize = 4 * 1024 * 1024;  // room for image fragments
    t.user_transports.push_back(udp);
  }
}

void set_security(dds::DomainParticipantQos& qos, const SecurityFiles& f) {
  auto& p = qos.properties().properties();
  auto file = [](const std::string& path) {
    if (!std::filesystem::is_regular_file(path)) throw BridgeError("DDS security: no file '" + path + "'");
    return "file://" + std::filesystem::absolute(path).string();
  };
  p.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file(f.identity_ca));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(f.certificate));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file(f.private_key));
  p.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file(f.permissions_ca));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file(f.governance));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file(f.permissions));
  p.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace

Participant::Participant(const BridgeOptions& options) : impl_(std::make_unique<Impl>()) {
  if (options.domain_id < 0 || options.domain_id > 232) {
    throw BridgeError("domain id must be in [0, 232], got " + std::to_string(options.domain_id));
  }
  impl_->options = options;
  load_profiles(options.profiles_path);
  auto* factory = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(options.participant_profile, qos) != ReturnCode_t::RETCODE_OK) {
    throw BridgeError("DDS profiles: '" + options.profiles_path + "' has no participant profile '" +
                      options.participant_profile + "'");
  }
  qos.name(options.participant_name);
  set_transports(qos, options);
  if (options.security) set_security(qos, *options.security);
  impl_->participant = factory->create_participant(static_cast<dds::DomainId_t>(options.domain_id), qos, impl_.get(),
                                                   dds::StatusMask::none());
  if (!impl_->participant) {
    throw BridgeError("could not create a DDS participant on domain " + std::to_string(options.domain_id) +
                      (options.security ? " (check the security files)" : ""));
  }
  impl_->publisher = impl_->participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  impl_->subscriber = impl_->participant->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (!impl_->publisher || !impl_->subscriber) throw BridgeError("could not create a DDS publisher or subscriber");
}

Participant::~Participant() {
  if (!impl_->participant) return;
  impl_->participant->set_listener(nullptr);
  impl_->participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(impl_->participant);
}

const BridgeOptions& Participant::options() const { return impl_->options; }

std::vector<DiscoveredEndpoint> Participant::discovered() const {
  const std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->discovered;
}

Participant::Impl& Participant::impl() { return *impl_; }

dds::Topic* Participant::Impl::topic_of(const std::string& dds_name, const std::string& type_name) {
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = topics.find(dds_name);
  if (it != topics.end()) {
    if (it->second->get_type_name() != type_name) {
      throw BridgeError("topic '" + dds_name + "' is of type " + it->second->get_type_name() + ", not " + type_name);
    }
    return it->second;
  }
  dds::Topic* t = participant->create_topic(dds_name, type_name, dds::TOPIC_QOS_DEFAULT);
  if (!t) throw BridgeError("could not create topic '" + dds_name + "' of type " + type_name);
  topics[dds_name] = t;
  return t;
}

dds::DataWriter* Participant::Impl::writer(dds::Topic* topic, const char* profile, dds::DataWriterListener* listener) {
  dds::DataWriter* w = publisher->create_datawriter_with_profile(topic, profile, listener);
  if (!w)
    throw BridgeError(std::string("could not create a writer on '") + topic->get_name() + "' with profile " + profile);
  return w;
}

dds::DataReader* Participant::Impl::reader(dds::Topic* topic, const char* profile, dds::DataReaderListener* listener) {
  dds::DataReader* r = subscriber->create_datareader_with_profile(topic, profile, listener);
  if (!r)
    throw BridgeError(std::string("could not create a reader on '") + topic->get_name() + "' with profile " + profile);
  return r;
}

void Participant::Impl::remove(dds::DataWriter* w) {
  if (w) publisher->delete_datawriter(w);
}
void Participant::Impl::remove(dds::DataReader* r) {
  if (!r) return;
  r->set_listener(nullptr);
  subscriber->delete_datareader(r);
}

void Participant::Impl::on_publisher_discovery(dds::DomainParticipant*, WriterDiscoveryInfo&& info) {
  if (info.status != WriterDiscoveryInfo::DISCOVERED_WRITER) return;
  const std::lock_guard<std::mutex> lock(mutex);
  discovered.push_back({info.info.topicName().to_string(), info.info.typeName().to_string(), true});
}

void Participant::Impl::on_subscriber_discovery(dds::DomainParticipant*, ReaderDiscoveryInfo&& info) {
  if (info.status != ReaderDiscoveryInfo::DISCOVERED_READER) return;
  const std::lock_guard<std::mutex> lock(mutex);
  discovered.push_back({info.info.topicName().to_string(), info.info.typeName().to_string(), false});
}

int matched_subscriptions(dds::DataWriter* w) {
  dds::PublicationMatchedStatus s;
  w->get_publication_matched_status(s);
  return s.current_count;
}

int matched_publications(dds::DataReader* r) {
  dds::SubscriptionMatchedStatus s;
  r->get_subscription_matched_status(s);
  return s.current_count;
}

}  // namespace cavla
