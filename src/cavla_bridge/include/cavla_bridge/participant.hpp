#pragma once
/// @file participant.hpp
/// One DDS participant per process, configured from the workspace's XML profile, and the topic
/// names of the DDS contract. No Fast DDS type appears here (pimpl).
///
/// @code
///   cavla::BridgeOptions options;            // domain 0, configs/dds/profiles.xml
///   options.domain_id = 7;
///   cavla::Participant participant(options);
///   cavla::TrajectoryPublisher trajectories(participant);
///   trajectories.publish(trajectory);        // rt/cavla/joint_trajectory
/// @endcode

#include <cavla_common/errors.hpp>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

/// Misuse of the bridge or a DDS entity that could not be created.
class BridgeError : public Error {
 public:
  using Error::Error;
};

/// How a participant's data travels.
enum class Transport {
  kProfile,       ///< as the XML profile says (shared memory and UDP, the default)
  kSharedMemory,  ///< shared memory only (same host)
  kUdp,           ///< UDPv4 only
};
const char* to_string(Transport t);
Transport transport_from_string(const std::string& s);  ///< "profile", "shm", "udp"; throws BridgeError

/// DDS Security (PKI-DH authentication, signed governance and permissions, AES-GCM), with files
/// from scripts/make_dds_certs.sh. Paths are plain file paths.
struct SecurityFiles {
  std::string identity_ca;     ///< the CA that signed every participant's certificate (PEM)
  std::string certificate;     ///< this participant's certificate (PEM)
  std::string private_key;     ///< its private key (PEM)
  std::string permissions_ca;  ///< the CA that signed governance and permissions (PEM)
  std::string governance;      ///< signed governance document (S/MIME .p7s)
  std::string permissions;     ///< signed permissions of this participant (S/MIME .p7s)
  /// The files of participant `name` in a directory written by make_dds_certs.sh.
  static SecurityFiles from_directory(const std::string& dir, const std::string& name);
};

struct BridgeOptions {
  int domain_id = 0;                                       ///< DDS domain, 0..232
  std::string profiles_path = "configs/dds/profiles.xml";  ///< loaded before any default is read
  std::string participant_name = "cavla";
  /// The participant profile of the XML: "cavla_participant", or "cavla_secure_policy" /
  /// "cavla_secure_controller" for DDS Security with the files in runs/dds_certs.
  std::string participant_profile = "cavla_participant";
  Transport transport = Transport::kProfile;
  /// Drop this percentage of DATA, DATA_FRAG, HEARTBEAT and ACKNACK messages (Fast DDS's test
  /// UDP transport; implies UDP). For fault tests.
  std::optional<int> drop_percent;
  std::optional<SecurityFiles> security;
};

/// Topic names as ROS names (without the rt/ prefix DDS adds).
struct Topics {
  std::string joint_trajectory = "cavla/joint_trajectory";          ///< trajectory_msgs/JointTrajectory
  std::string cartesian_trajectory = "cavla/cartesian_trajectory";  ///< trajectory_msgs/MultiDOFJointTrajectory
  std::string gripper_command = "cavla/gripper_command";            ///< control_msgs/GripperCommand
  std::string joint_states = "joint_states";                        ///< sensor_msgs/JointState
  /// `<camera>/color/image_raw`, `<camera>/depth/image_raw`, `<camera>/color/camera_info`.
  static std::string color_image(const std::string& camera) { return camera + "/color/image_raw"; }
  static std::string depth_image(const std::string& camera) { return camera + "/depth/image_raw"; }
  static std::string camera_info(const std::string& camera) { return camera + "/color/camera_info"; }
};

/// The DDS topic of a ROS topic name: "rt/" + name without a leading slash.
std::string dds_topic(const std::string& ros_topic);

/// A remote endpoint seen in discovery.
struct DiscoveredEndpoint {
  std::string topic;  ///< DDS topic name, e.g. "rt/joint_states"
  std::string type;   ///< DDS type name, e.g. "sensor_msgs::msg::dds_::JointState_"
  bool writer = true;
};

/// One DomainParticipant. Publishers and subscribers take it by reference and must not outlive it.
class Participant {
 public:
  /// Loads the XML profiles, then creates the participant. Throws BridgeError naming the
  /// profile file or the domain when that fails.
  explicit Participant(const BridgeOptions& options = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  const BridgeOptions& options() const;
  /// Remote writers and readers discovered so far.
  std::vector<DiscoveredEndpoint> discovered() const;

  struct Impl;
  Impl& impl();  ///< for the bridge's own classes

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
