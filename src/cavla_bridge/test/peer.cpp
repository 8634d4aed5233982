// The other process of the bridge's two-process tests. Each mode stops by itself.
//
// Every mode takes [--secure DIR --identity NAME] (DDS Security with make_dds_certs.sh's files).
//   cavla_bridge_peer controller --domain D --seconds S [--deadline S] [--drop P]
//       a kinematic ControllerEndpoint at 1 kHz, joint states at 100 Hz; prints "ready"
//   cavla_bridge_peer listen --domain D --seconds S --expect N [--drop P]
//       prints "ready", "matched" once a writer matched, then the header stamp (s) of every
//       JointTrajectory, one per line, until N arrived
//   cavla_bridge_peer mirror --domain D --seconds S
//       republishes every message type arriving on mirror/<name> on mirror/<name>/back
//   cavla_bridge_peer cameras --domain D --seconds S [--transport T]
//       publishes 640x480 RGB and 128x128 depth of camera "agentview" at 30 Hz; prints "sent N"
//   cavla_bridge_peer stream --domain D --seconds S
//       publishes a short trajectory from home every 50 ms (a policy replanning at 20 Hz)
#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include <control_msgs/msg/GripperCommandPubSubTypes.h>
#include <sensor_msgs/msg/CameraInfoPubSubTypes.h>
#include <sensor_msgs/msg/ImagePubSubTypes.h>
#include <sensor_msgs/msg/JointStatePubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>
#include <trajectory_msgs/msg/MultiDOFJointTrajectoryPubSubTypes.h>

#include "bridge_test_util.hpp"
#include "dds.hpp"

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const std::string mode = argv[1];
  cavla::BridgeOptions bridge;
  bridge.profiles_path = CAVLA_CONFIG_DIR "/dds/profiles.xml";
  bridge.participant_name = "peer_" + mode;
  double seconds = 10.0, deadline = 0.1;
  int expect = 0;
  std::string secure_dir, identity = mode;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    const char* v = argv[i + 1];
    if (flag == "--domain")
      bridge.domain_id = std::atoi(v);
    else if (flag == "--seconds")
      seconds = std::atof(v);
    else if (flag == "--deadline")
      deadline = std::atof(v);
    else if (flag == "--drop")
      bridge.drop_percent = std::atoi(v);
    else if (flag == "--expect")
      expect = std::atoi(v);
    else if (flag == "--secure")
      secure_dir = v;
    else if (flag == "--identity")
      identity = v;
    else if (flag == "--transport")
      bridge.transport = cavla::transport_from_string(v);
    else
      return 2;
  }
  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(clock::now() - start).count(); };
  if (!secure_dir.empty()) bridge.security = cavla::SecurityFiles::from_directory(secure_dir, identity);
  cavla::Participant participant(bridge);

  if (mode == "controller") {
    cavla::ControllerOptions o = cavla::test::panda_options();
    o.deadline_s = deadline;
    cavla::ControllerEndpoint controller(participant, o, cavla::test::home());
    std::cout << "ready" << std::endl;
    auto next = clock::now();
    for (long tick = 0; elapsed() < seconds; ++tick) {
      const cavla::Setpoint s = controller.update(elapsed());
      if (tick % 10 == 0) {
        cavla::RobotState state;
        state.stamp_s = elapsed();
        state.q = s.q;
        state.dq = s.dq;
        controller.publish_state(state);
      }
      next += std::chrono::milliseconds(1);
      std::this_thread::sleep_until(next);
    }
    std::cout << "accepted " << controller.accepted() << "\n";
    for (const auto& e : controller.events()) std::cout << e.what << ": " << e.cause << "\n";
    return 0;
  }
  if (mode == "listen") {
    auto& impl = participant.impl();
    std::mutex m;
    int received = 0;
    cavla::TakeAll<trajectory_msgs::msg::JointTrajectory> listener(
        [&](const trajectory_msgs::msg::JointTrajectory& msg, const cavla::dds::SampleInfo&) {
          const std::lock_guard<std::mutex> lock(m);
          std::cout << msg.header().stamp().sec() << std::endl;
          ++received;
        });
    auto* reader = impl.reader(impl.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>("cavla/joint_trajectory"),
                               cavla::kCommandReader, &listener);
    std::cout << "ready" << std::endl;
    // The writer may match this reader before this reader matches the writer (discovery under
    // loss is one-sided for a while): say when this side has matched too.
    while (cavla::matched_publications(reader) < 1 && elapsed() < seconds) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    std::cout << "matched" << std::endl;
    while (elapsed() < seconds) {
      {
        const std::lock_guard<std::mutex> lock(m);
        if (expect > 0 && received >= expect) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    impl.remove(reader);
    return 0;
  }
  if (mode == "stream") {  // a policy side: it reads the joint states too
    cavla::TrajectoryPublisher publisher(participant);
    cavla::StateSubscriber state(participant);
    std::cout << "ready" << std::endl;
    const cavla::ControllerOptions o = cavla::test::panda_options();
    while (elapsed() < seconds) {
      cavla::Trajectory t;
      t.joint_names = o.joint_names;
      for (int k = 0; k <= 500; ++k) {  // 0.5 s creeping at 0.02 rad/s, replaced every 50 ms
        cavla::TrajectorySample x;
        x.t_s = 0.001 * k;
        x.q = cavla::test::home() + Eigen::VectorXd::Constant(7, 0.02 * x.t_s);
        x.dq = Eigen::VectorXd::Constant(7, 0.02);
        x.ddq = Eigen::VectorXd::Zero(7);
        t.samples.push_back(x);
      }
      t.samples.front().dq.setZero();
      publisher.publish(t, 50);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return 0;
  }
  if (mode == "mirror") {  // every message type back on <topic>/back, as it came
    auto& impl = participant.impl();
    std::vector<std::unique_ptr<cavla::dds::DataReaderListener>> listeners;
    std::vector<cavla::dds::DataReader*> readers;
    std::mutex m;
    auto mirror = [&](auto type_tag, const std::string& topic) {
      using PubSub = typename decltype(type_tag)::first_type;
      using Msg = typename decltype(type_tag)::second_type;
      cavla::dds::DataWriter* back = impl.writer(impl.topic<PubSub>(topic + "/back"), cavla::kCommandWriter);
      listeners.push_back(std::make_unique<cavla::TakeAll<Msg>>([back, &m](Msg& msg, const cavla::dds::SampleInfo&) {
        const std::lock_guard<std::mutex> lock(m);
        back->write(&msg);
      }));
      readers.push_back(impl.reader(impl.topic<PubSub>(topic), cavla::kCommandReader, listeners.back().get()));
    };
    mirror(std::pair<trajectory_msgs::msg::JointTrajectoryPubSubType, trajectory_msgs::msg::JointTrajectory>{},
           "mirror/joint_trajectory");
    mirror(std::pair<trajectory_msgs::msg::MultiDOFJointTrajectoryPubSubType,
                     trajectory_msgs::msg::MultiDOFJointTrajectory>{},
           "mirror/cartesian_trajectory");
    mirror(std::pair<sensor_msgs::msg::JointStatePubSubType, sensor_msgs::msg::JointState>{}, "mirror/joint_states");
    mirror(std::pair<sensor_msgs::msg::ImagePubSubType, sensor_msgs::msg::Image>{}, "mirror/image");
    mirror(std::pair<sensor_msgs::msg::CameraInfoPubSubType, sensor_msgs::msg::CameraInfo>{}, "mirror/camera_info");
    mirror(std::pair<control_msgs::msg::GripperCommandPubSubType, control_msgs::msg::GripperCommand>{},
           "mirror/gripper_command");
    std::cout << "ready" << std::endl;
    while (elapsed() < seconds) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    for (auto* r : readers) impl.remove(r);
    return 0;
  }
  if (mode == "cameras") {  // 640x480 RGB (900 KB) and 128x128 float depth (64 KB) at 30 Hz
    cavla::CameraPublisher camera(participant, "agentview");
    cavla::RgbdFrame f;
    f.camera = "agentview";
    f.rgb = cavla::Image<std::uint8_t>(640, 480, 3, 90);
    f.depth = cavla::Image<float>(128, 128, 1, 0.8f);
    const cavla::CameraModel model = cavla::CameraModel::from_fovy("agentview", 640, 480, 45.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // discovery
    std::cout << "ready" << std::endl;
    auto next = clock::now();
    int sent = 0;
    while (elapsed() < seconds) {
      f.stamp_s = elapsed();
      f.rgb.data[0] = static_cast<std::uint8_t>(sent);
      camera.publish(f, model);
      ++sent;
      next += std::chrono::microseconds(33333);
      std::this_thread::sleep_until(next);
    }
    std::cout << "sent " << sent << std::endl;
    return 0;
  }
  return 2;
}
