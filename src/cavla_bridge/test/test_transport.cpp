// Two processes over loopback: discovery names, reliable delivery under packet loss, and the
// watchdogs when a peer dies. Every peer stops by itself; the tests bound every wait.
#include <gtest/gtest.h>
#include <unistd.h>
#include <algorithm>

#include <cavla_bridge/controller.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <control_msgs/msg/GripperCommandPubSubTypes.h>
#include <sensor_msgs/msg/CameraInfoPubSubTypes.h>
#include <sensor_msgs/msg/ImagePubSubTypes.h>
#include <sensor_msgs/msg/JointStatePubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>
#include <trajectory_msgs/msg/MultiDOFJointTrajectoryPubSubTypes.h>

#include "bridge_test_util.hpp"
#include "convert.hpp"
#include "dds.hpp"
#include "subprocess.hpp"

namespace {

using clock_type = std::chrono::steady_clock;

/// A child process running cavla_bridge_peer.
class Peer : public cavla::Subprocess {
 public:
  explicit Peer(std::vector<std::string> args) : Subprocess(with_exe(std::move(args))) {}

 private:
  static std::vector<std::string> with_exe(std::vector<std::string> args) {
    args.insert(args.begin(), CAVLA_BRIDGE_PEER);
    return args;
  }
};

std::string domain() { return std::to_string(cavla::test::test_domain()); }

bool eventually(const std::function<bool()>& f, double timeout_s) {
  const auto end = clock_type::now() + std::chrono::duration<double>(timeout_s);
  while (!f()) {
    if (clock_type::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

}  // namespace

/// Sends `msgs` to the mirror peer on `topic` and returns what came back, in order.
template <class PubSub, class Msg>
std::vector<Msg> through_peer(cavla::Participant& participant, const std::string& topic, std::vector<Msg> msgs) {
  auto& impl = participant.impl();
  std::mutex m;
  std::vector<Msg> back;
  cavla::TakeAll<Msg> listener([&](Msg& msg, const cavla::dds::SampleInfo&) {
    const std::lock_guard<std::mutex> lock(m);
    back.push_back(msg);
  });
  cavla::dds::DataReader* reader = impl.reader(impl.topic<PubSub>(topic + "/back"), cavla::kCommandReader, &listener);
  cavla::dds::DataWriter* writer = impl.writer(impl.topic<PubSub>(topic), cavla::kCommandWriter);
  const bool matched = eventually(
      [&] { return cavla::matched_subscriptions(writer) >= 1 && cavla::matched_publications(reader) >= 1; }, 20);
  EXPECT_TRUE(matched) << topic;
  for (Msg& msg : msgs) {
    EXPECT_TRUE(writer->write(&msg));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // keep-last 10: stay within the history
  }
  eventually(
      [&] {
        const std::lock_guard<std::mutex> lock(m);
        return back.size() >= msgs.size();
      },
      10);
  impl.remove(writer);
  impl.remove(reader);
  const std::lock_guard<std::mutex> lock(m);
  return back;
}

TEST(TwoProcesses, EveryMessageTypeRoundTripsThroughAnotherProcessFieldByField) {
  Peer mirror({"mirror", "--domain", domain(), "--seconds", "60"});
  ASSERT_EQ(mirror.line(), "ready");
  cavla::Participant participant(cavla::test::bridge_options("round_trip"));

  cavla::Trajectory t;
  t.joint_names = cavla::test::panda_options().joint_names;
  for (int k = 0; k < 1000; ++k) {
    cavla::TrajectorySample x;
    x.t_s = 0.001 * k;
    x.q = cavla::test::home() * (1.0 + 1e-4 * k);
    x.dq = Eigen::VectorXd::Constant(7, 1e-3 * k);
    x.ddq = Eigen::VectorXd::Constant(7, -0.25);
    x.X_BE.translation() = Eigen::Vector3d(0.4, 0.1 * x.t_s, 0.3);
    t.samples.push_back(x);
  }
  std::vector<trajectory_msgs::msg::JointTrajectory> trajectories = {
      trajectory_msgs::msg::JointTrajectory{}, cavla::convert::to_msg(t, 1, 3.5)};  // empty, 1000 x 7
  trajectories[1].points()[7].effort({1.0, -2.0});
  EXPECT_EQ((through_peer<trajectory_msgs::msg::JointTrajectoryPubSubType>(participant, "mirror/joint_trajectory",
                                                                           trajectories)),
            trajectories);

  std::vector<trajectory_msgs::msg::MultiDOFJointTrajectory> cartesian = {
      trajectory_msgs::msg::MultiDOFJointTrajectory{}, cavla::convert::to_cartesian_msg(t, 10, "tcp")};
  EXPECT_EQ((through_peer<trajectory_msgs::msg::MultiDOFJointTrajectoryPubSubType>(
                participant, "mirror/cartesian_trajectory", cartesian)),
            cartesian);

  cavla::RobotState state;
  state.stamp_s = 12.25;
  state.q = cavla::test::home();
  state.dq = Eigen::VectorXd::LinSpaced(7, -0.3, 0.3);
  std::vector<sensor_msgs::msg::JointState> states = {sensor_msgs::msg::JointState{},
                                                      cavla::convert::to_msg(state, t.joint_names)};
  states[1].effort({0.5, 0.25, 0, 0, 0, 0, 1});
  EXPECT_EQ((through_peer<sensor_msgs::msg::JointStatePubSubType>(participant, "mirror/joint_states", states)), states);

  cavla::RgbdFrame f;
  f.camera = "agentview";
  f.stamp_s = 1.0;
  f.rgb = cavla::Image<std::uint8_t>(640, 480, 3);
  for (std::size_t i = 0; i < f.rgb.data.size(); ++i) f.rgb.data[i] = static_cast<std::uint8_t>(i * 7);
  f.depth = cavla::Image<float>(128, 128, 1, 0.6f);
  std::vector<sensor_msgs::msg::Image> images = {sensor_msgs::msg::Image{}, cavla::convert::color_msg(f),
                                                 cavla::convert::depth_msg(f, cavla::DepthEncoding::k32FC1),
                                                 cavla::convert::depth_msg(f, cavla::DepthEncoding::k16UC1)};
  EXPECT_EQ((through_peer<sensor_msgs::msg::ImagePubSubType>(participant, "mirror/image", images)), images);

  std::vector<sensor_msgs::msg::CameraInfo> infos = {
      cavla::convert::to_msg(cavla::CameraModel::from_fovy("eye_in_hand", 128, 128, 75.0), 2.0)};
  infos[0].roi().do_rectify(true);
  infos[0].binning_x(2);
  EXPECT_EQ((through_peer<sensor_msgs::msg::CameraInfoPubSubType>(participant, "mirror/camera_info", infos)), infos);

  std::vector<control_msgs::msg::GripperCommand> grippers(2);
  grippers[1].position(0.021);
  grippers[1].max_effort(40.0);
  EXPECT_EQ(
      (through_peer<control_msgs::msg::GripperCommandPubSubType>(participant, "mirror/gripper_command", grippers)),
      grippers);
}

TEST(TwoProcesses, DiscoverySeesExactlyTheRos2TopicAndTypeNames) {
  Peer controller({"controller", "--domain", domain(), "--seconds", "20"});
  ASSERT_EQ(controller.line(), "ready");
  cavla::Participant participant(cavla::test::bridge_options("observer"));
  auto seen = [&](const std::string& topic, const std::string& type, bool writer) {
    for (const auto& e : participant.discovered()) {
      if (e.topic == topic && e.type == type && e.writer == writer) return true;
    }
    return false;
  };
  EXPECT_TRUE(eventually([&] { return seen("rt/joint_states", "sensor_msgs::msg::dds_::JointState_", true); }, 10));
  EXPECT_TRUE(eventually(
      [&] { return seen("rt/cavla/joint_trajectory", "trajectory_msgs::msg::dds_::JointTrajectory_", false); }, 10));
  EXPECT_TRUE(eventually(
      [&] { return seen("rt/cavla/gripper_command", "control_msgs::msg::dds_::GripperCommand_", false); }, 10));
}

TEST(TwoProcesses, EveryReliableCommandArrivesInOrderAtTenAndThirtyPercentLoss) {
  for (int drop : {10, 30}) {
    SCOPED_TRACE("drop " + std::to_string(drop) + "%");
    const int n = 40;
    Peer listener({"listen", "--domain", domain(), "--seconds", "60", "--expect", std::to_string(n), "--drop",
                   std::to_string(drop)});
    ASSERT_EQ(listener.line(), "ready");
    cavla::BridgeOptions options = cavla::test::bridge_options("lossy_sender");
    options.drop_percent = drop;
    cavla::Participant participant(options);
    cavla::TrajectoryPublisher publisher(participant);
    ASSERT_TRUE(publisher.wait_for_subscribers(1, 30.0));
    ASSERT_EQ(listener.line(), "matched");  // both sides: a volatile writer keeps nothing for late readers
    const cavla::Trajectory t = cavla::test::at_home();
    for (int i = 0; i < n; ++i) {  // the policy's 20 Hz; the stamp carries the sequence
      publisher.publish(t, 1, static_cast<double>(i));
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::vector<int> got;
    for (std::string l = listener.line(); !l.empty(); l = listener.line()) got.push_back(std::stoi(l));
    EXPECT_EQ(listener.wait(), 0);
    std::vector<int> expected(n);
    for (int i = 0; i < n; ++i) expected[static_cast<std::size_t>(i)] = i;
    EXPECT_EQ(got, expected);
  }
}

TEST(TwoProcesses, KillingThePublisherMidStreamMakesTheControllerStopAndHold) {
  cavla::Participant participant(cavla::test::bridge_options("controller"));
  cavla::ControllerOptions o = cavla::test::panda_options();
  o.deadline_s = 0.1;
  cavla::ControllerEndpoint controller(participant, o, cavla::test::home());
  Peer policy({"stream", "--domain", domain(), "--seconds", "30"});
  ASSERT_EQ(policy.line(), "ready");
  const auto t0 = clock_type::now();
  auto now = [&] { return std::chrono::duration<double>(clock_type::now() - t0).count(); };
  // A controller's cycle: publish the measured state, then update the setpoint.
  cavla::RobotState measured;
  measured.q = cavla::test::home();
  measured.dq = Eigen::VectorXd::Zero(7);
  double longest_cycle_s = 0.0;
  auto cycle = [&] {
    const double start = now();
    measured.stamp_s = start;
    controller.publish_state(measured);
    const cavla::ControllerMode mode = controller.update(now()).mode;
    longest_cycle_s = std::max(longest_cycle_s, now() - start);
    return mode;
  };
  ASSERT_TRUE(eventually([&] { return cycle() == cavla::ControllerMode::kTracking; }, 20));
  // Track for half a second, then kill the policy, which reads the joint states.
  while (now() < 1.0) {
    EXPECT_EQ(cycle(), cavla::ControllerMode::kTracking);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  policy.kill();
  const double killed = now();
  longest_cycle_s = 0.0;
  ASSERT_TRUE(eventually([&] { return cycle() != cavla::ControllerMode::kTracking; }, 5));
  const double detected = now() - killed;
  EXPECT_LE(detected, 2 * o.deadline_s) << "detected after " << detected << " s";
  EXPECT_TRUE(eventually([&] { return cycle() == cavla::ControllerMode::kHolding; }, 5));
  // Publishing to the dead reader must not stall the controller's cycle, until discovery drops it.
  while (now() - killed < 1.5) {
    cycle();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  EXPECT_LE(longest_cycle_s, o.deadline_s) << "a controller cycle waited on the network";
}

TEST(TwoProcesses, KillingTheControllerMakesThePolicySideHoldAndSayWhy) {
  Peer controller({"controller", "--domain", domain(), "--seconds", "30"});
  ASSERT_EQ(controller.line(), "ready");
  cavla::Participant participant(cavla::test::bridge_options("policy"));
  cavla::PolicyLink link(participant, 0.1);
  ASSERT_TRUE(eventually([&] { return link.state().age_s() < 0.05; }, 20));
  const cavla::Trajectory t = cavla::test::at_home();
  ASSERT_TRUE(eventually([&] { return link.send(t, 1) == cavla::SendStatus::kSent; }, 10)) << link.last_reason();
  controller.kill();
  const auto killed = clock_type::now();
  double longest_send_s = 0.0;  // an inline write to the dead process blocked for 1 s (ARCHITECTURE.md)
  auto timed_send = [&] {
    const auto start = clock_type::now();
    const cavla::SendStatus s = link.send(t, 1);
    longest_send_s = std::max(longest_send_s, std::chrono::duration<double>(clock_type::now() - start).count());
    return s;
  };
  ASSERT_TRUE(eventually([&] { return timed_send() != cavla::SendStatus::kSent; }, 5));
  const double detected = std::chrono::duration<double>(clock_type::now() - killed).count();
  EXPECT_LE(detected, 2 * link.deadline_s()) << "detected after " << detected << " s";
  EXPECT_LE(longest_send_s, link.deadline_s()) << "a send() waited on the network";
  EXPECT_NE(link.last_reason().find("robot state is"), std::string::npos) << link.last_reason();
  // The holds keep going out without waiting either, until discovery drops the controller.
  for (int i = 0; i < 100; ++i) {
    EXPECT_NE(timed_send(), cavla::SendStatus::kSent);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_LE(longest_send_s, link.deadline_s()) << "a held send() waited on the network";
  std::printf("commands replaced before a blocked write sent them: %zu\n", link.superseded());
}

TEST(TwoProcesses, LargeImagesStreamAt30HzOverSharedMemoryAndUdp) {
  for (const std::string transport : {"shm", "udp"}) {
    SCOPED_TRACE(transport);
    cavla::BridgeOptions o = cavla::test::bridge_options("camera_reader");
    o.transport = cavla::transport_from_string(transport);
    cavla::Participant participant(o);
    cavla::CameraSubscriber camera(participant, "agentview");
    Peer publisher({"cameras", "--domain", domain(), "--seconds", "10", "--transport", transport});
    ASSERT_EQ(publisher.line(), "ready");
    const std::string sent_line = publisher.line();
    ASSERT_EQ(sent_line.rfind("sent ", 0), 0u) << sent_line;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const double sent = std::stod(sent_line.substr(5));
    const double color_loss = 1.0 - static_cast<double>(camera.received_color()) / sent;
    const double depth_loss = 1.0 - static_cast<double>(camera.received_depth()) / sent;
    std::printf("%s: %.0f frames sent; loss: colour 640x480 %.1f %%, depth 128x128 %.1f %% (best effort)\n",
                transport.c_str(), sent, 100.0 * color_loss, 100.0 * depth_loss);
    // Best effort may drop under load; most frames must arrive, whole.
    EXPECT_LE(color_loss, 0.2);
    EXPECT_LE(depth_loss, 0.2);
    const auto frame = camera.latest();
    ASSERT_TRUE(frame.has_value());
    EXPECT_EQ(frame->rgb.width, 640);
    EXPECT_EQ(frame->depth.at(64, 64), 0.8f);
    ASSERT_TRUE(camera.camera_model().has_value());
    EXPECT_EQ(camera.camera_model()->height, 480);
  }
}
