// Messages through CDR and through the converters, field by field.
#include <gtest/gtest.h>

#include <builtin_interfaces/msg/TimePubSubTypes.h>
#include <control_msgs/msg/GripperCommandPubSubTypes.h>
#include <sensor_msgs/msg/CameraInfoPubSubTypes.h>
#include <sensor_msgs/msg/ImagePubSubTypes.h>
#include <sensor_msgs/msg/JointStatePubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>
#include <trajectory_msgs/msg/MultiDOFJointTrajectoryPubSubTypes.h>

#include <cmath>
#include <limits>

#include "convert.hpp"

namespace {

using eprosima::fastrtps::rtps::SerializedPayload_t;

/// Serializes with the generated type support, checks the encapsulation is plain little-endian
/// CDR (XCDR1), and deserializes into a fresh message.
template <class PubSub, class Msg>
Msg through_cdr(Msg& in, std::vector<std::uint8_t>* bytes = nullptr) {
  PubSub type;
  SerializedPayload_t payload(type.getSerializedSizeProvider(&in)());
  EXPECT_TRUE(type.serialize(&in, &payload));
  EXPECT_EQ(payload.data[0], 0x00);
  EXPECT_EQ(payload.data[1], 0x01);  // CDR_LE
  if (bytes) bytes->assign(payload.data, payload.data + payload.length);
  Msg out;
  EXPECT_TRUE(type.deserialize(&payload, &out));
  return out;
}

cavla::Trajectory ramp(int samples, int joints) {
  cavla::Trajectory t;
  for (int j = 0; j < joints; ++j) t.joint_names.push_back("panda_joint" + std::to_string(j + 1));
  for (int k = 0; k < samples; ++k) {
    cavla::TrajectorySample s;
    s.t_s = 0.001 * k;
    s.q = Eigen::VectorXd::LinSpaced(joints, 0.1, 0.7) * (1.0 + 0.001 * k);
    s.dq = Eigen::VectorXd::Constant(joints, 0.001 * k);
    s.ddq = Eigen::VectorXd::Constant(joints, -0.5);
    s.X_BE.translation() = Eigen::Vector3d(0.4 + 1e-4 * k, 0.0, 0.3);
    t.samples.push_back(s);
  }
  return t;
}

}  // namespace

TEST(Wire, TimeIsInt32SecondsThenUint32NanosecondsInPlainCdr) {
  builtin_interfaces::msg::Time t;
  t.sec(1);
  t.nanosec(2);
  std::vector<std::uint8_t> bytes;
  const auto back = through_cdr<builtin_interfaces::msg::TimePubSubType>(t, &bytes);
  EXPECT_EQ(bytes, (std::vector<std::uint8_t>{0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0}));
  EXPECT_EQ(back, t);
  EXPECT_EQ(builtin_interfaces::msg::TimePubSubType().getName(), std::string("builtin_interfaces::msg::dds_::Time_"));
}

TEST(Wire, EveryMessageRoundTripsFieldByFieldWithEmptyAndLargeSequences) {
  // JointTrajectory: empty, then 1000 points x 7 joints.
  trajectory_msgs::msg::JointTrajectory empty;
  EXPECT_EQ(through_cdr<trajectory_msgs::msg::JointTrajectoryPubSubType>(empty), empty);
  auto big = cavla::convert::to_msg(ramp(1000, 7), 1, 12.5);
  ASSERT_EQ(big.points().size(), 1000u);
  big.points()[3].effort({1.0, 2.0});
  EXPECT_EQ(through_cdr<trajectory_msgs::msg::JointTrajectoryPubSubType>(big), big);

  auto cart = cavla::convert::to_cartesian_msg(ramp(200, 7), 10, "tcp");
  cart.points()[0].accelerations(cart.points()[0].velocities());
  EXPECT_EQ(through_cdr<trajectory_msgs::msg::MultiDOFJointTrajectoryPubSubType>(cart), cart);

  cavla::RobotState state;
  state.stamp_s = 3.25;
  state.q = Eigen::VectorXd::LinSpaced(7, -1.0, 1.0);
  state.dq = Eigen::VectorXd::LinSpaced(7, 0.0, 0.6);
  auto js = cavla::convert::to_msg(state, ramp(1, 7).joint_names);
  js.effort({});
  EXPECT_EQ(through_cdr<sensor_msgs::msg::JointStatePubSubType>(js), js);

  cavla::RgbdFrame frame;
  frame.camera = "agentview";
  frame.stamp_s = 1.5;
  frame.rgb = cavla::Image<std::uint8_t>(640, 480, 3, 7);
  frame.depth = cavla::Image<float>(128, 128, 1, 0.75f);
  auto color = cavla::convert::color_msg(frame);  // 900 KB
  EXPECT_EQ(through_cdr<sensor_msgs::msg::ImagePubSubType>(color), color);
  auto depth = cavla::convert::depth_msg(frame, cavla::DepthEncoding::k32FC1);
  EXPECT_EQ(through_cdr<sensor_msgs::msg::ImagePubSubType>(depth), depth);

  const auto camera = cavla::CameraModel::from_fovy("agentview", 128, 128, 45.0);
  auto info = cavla::convert::to_msg(camera, 1.5);
  EXPECT_EQ(through_cdr<sensor_msgs::msg::CameraInfoPubSubType>(info), info);

  control_msgs::msg::GripperCommand g;
  g.position(0.04);
  g.max_effort(40.0);
  EXPECT_EQ(through_cdr<control_msgs::msg::GripperCommandPubSubType>(g), g);
}

TEST(Wire, TypeNamesFollowRos2sDdsMangling) {
  EXPECT_EQ(trajectory_msgs::msg::JointTrajectoryPubSubType().getName(),
            std::string("trajectory_msgs::msg::dds_::JointTrajectory_"));
  EXPECT_EQ(sensor_msgs::msg::JointStatePubSubType().getName(), std::string("sensor_msgs::msg::dds_::JointState_"));
  EXPECT_EQ(control_msgs::msg::GripperCommandPubSubType().getName(),
            std::string("control_msgs::msg::dds_::GripperCommand_"));
  EXPECT_EQ(cavla::dds_topic("/joint_states"), "rt/joint_states");
  EXPECT_EQ(cavla::dds_topic("cavla/joint_trajectory"), "rt/cavla/joint_trajectory");
}

TEST(Convert, TrajectoriesKeepEveryStrideSampleAndTheLast) {
  const auto msg = cavla::convert::to_msg(ramp(25, 7), 10, 0.0);
  ASSERT_EQ(msg.points().size(), 4u);  // samples 0, 10, 20 and the last, 24
  EXPECT_NEAR(cavla::convert::from_duration(msg.points().back().time_from_start()), 0.024, 1e-9);
  const auto points = cavla::convert::points_from_msg(trajectory_msgs::msg::JointTrajectory(msg));
  EXPECT_EQ(points[1].positions.size(), 7u);
  EXPECT_EQ(points[1].accelerations[0], -0.5);
  EXPECT_THROW(cavla::convert::to_msg(ramp(5, 7), 0, 0.0), cavla::BridgeError);
}

TEST(Convert, DepthTravelsAsMetresOrMillimetresAndComesBackInMetres) {
  cavla::RgbdFrame f;
  f.camera = "wrist";
  f.depth = cavla::Image<float>(4, 2, 1, 0.5f);
  f.depth.at(0, 1) = std::numeric_limits<float>::quiet_NaN();
  f.depth.at(1, 3) = 1.2345f;
  const auto m32 = cavla::convert::depth_from_msg(cavla::convert::depth_msg(f, cavla::DepthEncoding::k32FC1));
  EXPECT_EQ(m32.at(1, 3), 1.2345f);
  EXPECT_TRUE(std::isnan(m32.at(0, 1)));
  const auto m16 = cavla::convert::depth_from_msg(cavla::convert::depth_msg(f, cavla::DepthEncoding::k16UC1));
  EXPECT_NEAR(m16.at(1, 3), 1.235f, 1e-6f);  // millimetres
  EXPECT_EQ(m16.at(0, 1), 0.0f);             // invalid becomes ROS's "no return"
  EXPECT_EQ(m16.at(0, 0), 0.5f);

  // A big-endian 16UC1 image from another machine reads the same.
  sensor_msgs::msg::Image be;
  be.encoding("16UC1");
  be.width(1);
  be.height(1);
  be.step(2);
  be.is_bigendian(1);
  be.data({0x03, 0xE8});  // 1000 mm
  EXPECT_EQ(cavla::convert::depth_from_msg(be).at(0, 0), 1.0f);
  be.encoding("8UC1");
  EXPECT_THROW(cavla::convert::depth_from_msg(be), cavla::BridgeError);
}

TEST(Convert, CameraInfoCarriesEachCamerasOwnIntrinsics) {
  const auto a = cavla::CameraModel::from_fovy("agentview", 128, 128, 45.0);
  const auto w = cavla::CameraModel::from_fovy("eye_in_hand", 128, 128, 75.0);
  const auto a2 = cavla::convert::from_msg(cavla::convert::to_msg(a, 0.0), "agentview");
  const auto w2 = cavla::convert::from_msg(cavla::convert::to_msg(w, 0.0), "eye_in_hand");
  EXPECT_DOUBLE_EQ(a2.fx, a.fx);
  EXPECT_DOUBLE_EQ(w2.fy, w.fy);
  EXPECT_NE(a2.fx, w2.fx);
  EXPECT_DOUBLE_EQ(a2.cx, a.cx);
}

TEST(Convert, JointStatesRefuseMismatchedSizes) {
  cavla::RobotState s;
  s.q = Eigen::VectorXd::Zero(7);
  s.dq = Eigen::VectorXd::Zero(6);
  EXPECT_THROW(cavla::convert::to_msg(s, ramp(1, 7).joint_names), cavla::BridgeError);
  sensor_msgs::msg::JointState m;
  m.name({"a", "b"});
  m.position({1.0});
  EXPECT_THROW(cavla::convert::from_msg(m), cavla::BridgeError);
  EXPECT_THROW(cavla::convert::to_time(-1.0), cavla::BridgeError);
  const auto carried = cavla::convert::to_time(12.9999999996);  // rounds up into the next second
  EXPECT_EQ(carried.sec(), 13);
  EXPECT_EQ(carried.nanosec(), 0u);
}
