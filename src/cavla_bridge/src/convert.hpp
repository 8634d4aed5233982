#pragma once
// Private: the workspace's types <-> the ROS 2 messages (fastddsgen classes), and the messages
// as JSON for `cavla bridge echo`.

#include <builtin_interfaces/msg/Duration.h>
#include <builtin_interfaces/msg/Time.h>
#include <control_msgs/msg/GripperCommand.h>
#include <sensor_msgs/msg/CameraInfo.h>
#include <sensor_msgs/msg/Image.h>
#include <sensor_msgs/msg/JointState.h>
#include <trajectory_msgs/msg/JointTrajectory.h>
#include <trajectory_msgs/msg/MultiDOFJointTrajectory.h>

#include <cavla_common/types.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cavla_bridge/endpoints.hpp"

namespace cavla::convert {

builtin_interfaces::msg::Time to_time(double t_s);
double from_time(const builtin_interfaces::msg::Time& t);
builtin_interfaces::msg::Duration to_duration(double t_s);
double from_duration(const builtin_interfaces::msg::Duration& d);

/// Every `stride`-th sample and the last, with positions, velocities and accelerations.
trajectory_msgs::msg::JointTrajectory to_msg(const Trajectory& trajectory, int stride, double stamp_s);
/// The same into an existing message, reusing its memory (a publisher's steady state allocates
/// nothing).
void fill_msg(const Trajectory& trajectory, int stride, double stamp_s, trajectory_msgs::msg::JointTrajectory& msg);
/// Moves the points out of `msg` (pass a copy to keep it).
std::vector<JointTrajectoryPoint> points_from_msg(trajectory_msgs::msg::JointTrajectory&& msg);
trajectory_msgs::msg::MultiDOFJointTrajectory to_cartesian_msg(const Trajectory& trajectory, int stride,
                                                               const std::string& frame);
/// The TCP poses and twists of a one-frame MultiDOFJointTrajectory, as trajectory samples.
std::vector<TrajectorySample> samples_from_msg(const trajectory_msgs::msg::MultiDOFJointTrajectory& msg);

sensor_msgs::msg::JointState to_msg(const RobotState& state, const std::vector<std::string>& joint_names);
RobotState from_msg(const sensor_msgs::msg::JointState& msg);

sensor_msgs::msg::Image color_msg(const RgbdFrame& frame);
sensor_msgs::msg::Image depth_msg(const RgbdFrame& frame, DepthEncoding encoding);
/// rgb8 or bgr8 into H x W x 3 RGB. Throws BridgeError on another encoding or a short buffer.
Image<std::uint8_t> rgb_from_msg(const sensor_msgs::msg::Image& msg);
/// 32FC1 (m) or 16UC1 (mm; 0 = no return) into metres, either byte order.
Image<float> depth_from_msg(const sensor_msgs::msg::Image& msg);

sensor_msgs::msg::CameraInfo to_msg(const CameraModel& camera, double stamp_s);
/// Intrinsics and size from K; name and pose are the caller's (CameraInfo carries neither).
CameraModel from_msg(const sensor_msgs::msg::CameraInfo& msg, const std::string& name);

nlohmann::json to_json(const trajectory_msgs::msg::JointTrajectory& m);
nlohmann::json to_json(const trajectory_msgs::msg::MultiDOFJointTrajectory& m);
nlohmann::json to_json(const sensor_msgs::msg::JointState& m);
nlohmann::json to_json(const sensor_msgs::msg::Image& m);  ///< the data as its size, not its bytes
nlohmann::json to_json(const sensor_msgs::msg::CameraInfo& m);
nlohmann::json to_json(const control_msgs::msg::GripperCommand& m);

}  // namespace cavla::convert
