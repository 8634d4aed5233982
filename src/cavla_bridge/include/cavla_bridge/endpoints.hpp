#pragma once
/// @file endpoints.hpp
/// Typed publishers and subscribers of the DDS contract, in the workspace's own types. QoS comes
/// from the XML profile: commands and joint states reliable, keep-last 10; camera streams
/// best-effort, keep-last 5.
///
/// @code
///   cavla::Participant participant;
///   cavla::PolicyLink link(participant);                // joint_states in, trajectories out
///   if (link.send(trajectory) != cavla::SendStatus::kSent) { /* held: see link.last_reason() */ }
/// @endcode

#include <Eigen/Core>
#include <cavla_common/types.hpp>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_bridge/participant.hpp"

namespace cavla {

/// How depth images travel: 32FC1 in metres or 16UC1 in millimetres (both are read).
enum class DepthEncoding { k32FC1, k16UC1 };

/// Where a command publisher's DDS write runs.
enum class WriteMode {
  /// On the caller's thread: publish() returns once DDS has the sample. A write to a reader
  /// whose process died can block for seconds, until discovery drops the reader.
  kInline,
  /// On the publisher's sender thread: publish() converts and checks the message, queues it and
  /// returns. While a write is blocked, a newer command replaces the queued one of the same
  /// topic (a trajectory or hold supersedes the previous one). The destructor sends what is
  /// queued. What PolicyLink uses, so that a dead controller cannot stall the loop.
  kBackground,
};

/// Publishes trajectory_msgs/JointTrajectory (and MultiDOFJointTrajectory for Cartesian mode).
class TrajectoryPublisher {
 public:
  explicit TrajectoryPublisher(Participant& participant, const Topics& topics = {},
                               WriteMode mode = WriteMode::kInline);
  ~TrajectoryPublisher();
  /// Every `stride`-th sample (and the last) with positions, velocities and accelerations, so that
  /// ros2_control's joint_trajectory_controller interpolates quintically. The header stamp is
  /// `stamp_s` (0: start on receipt, as ROS does). Throws BridgeError on an invalid trajectory.
  void publish(const Trajectory& trajectory, int stride = 10, double stamp_s = 0.0);
  /// The TCP poses and twists of every `stride`-th sample, as one multi-DOF joint `frame`.
  void publish_cartesian(const Trajectory& trajectory, int stride = 10, const std::string& frame = "tcp");
  /// A trajectory with no points: joint_trajectory_controller and ControllerEndpoint stop and hold.
  void publish_hold(const std::vector<std::string>& joint_names);
  int matched() const;  ///< matched joint-trajectory subscribers (never waits on the writer)
  /// Commands replaced in the queue before they were written (kBackground; 0 for kInline).
  std::size_t superseded() const;
  /// Waits until at least `n` subscribers matched; false on timeout.
  bool wait_for_subscribers(int n, double timeout_s) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Publishes control_msgs/GripperCommand.
class GripperPublisher {
 public:
  explicit GripperPublisher(Participant& participant, const Topics& topics = {}, WriteMode mode = WriteMode::kInline);
  ~GripperPublisher();
  /// Throws BridgeError on a negative or non-finite width or effort.
  void publish(double width_m, double max_effort_n = 40.0);
  int matched() const;
  std::size_t superseded() const;  ///< as TrajectoryPublisher::superseded

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The controller side's sensor_msgs/JointState publisher.
class StatePublisher {
 public:
  StatePublisher(Participant& participant, std::vector<std::string> joint_names, const Topics& topics = {});
  ~StatePublisher();
  /// q and dq of `state`, stamped with state.stamp_s. Throws BridgeError on a size mismatch.
  void publish(const RobotState& state);
  int matched() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The latest sensor_msgs/JointState, as a RobotState (q, dq, stamp; the pose is the caller's
/// forward kinematics).
class StateSubscriber {
 public:
  explicit StateSubscriber(Participant& participant, const Topics& topics = {});
  ~StateSubscriber();
  std::optional<RobotState> latest() const;
  /// The latest message as the arm's state (see arm_state()), names and values from one message.
  std::optional<RobotState> latest_arm(const std::vector<std::string>& joint_names,
                                       const std::vector<std::string>& finger_joint_names) const;
  std::vector<std::string> joint_names() const;  ///< of the latest message
  /// Seconds since the latest message arrived (steady clock); infinity before the first.
  double age_s() const;
  std::size_t received() const;
  int matched() const;  ///< matched joint-state publishers
  /// Waits for a message newer than the one seen so far; false on timeout.
  bool wait_for_message(double timeout_s) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The arm's state from a joint-state message's (`state`, with the message's `names`): the
/// positions and velocities of `joint_names` in that order, and the gripper width as the sum
/// of the `finger_joint_names`' positions when the message has them (else state's own width).
/// Throws BridgeError naming an arm joint the message lacks.
RobotState arm_state(const RobotState& state, const std::vector<std::string>& names,
                     const std::vector<std::string>& joint_names, const std::vector<std::string>& finger_joint_names);

/// One camera's sensor_msgs/Image streams (colour and depth) and CameraInfo.
class CameraPublisher {
 public:
  CameraPublisher(Participant& participant, std::string camera, DepthEncoding depth = DepthEncoding::k32FC1);
  ~CameraPublisher();
  /// Colour (rgb8), depth and the camera's info, all with frame.stamp_s.
  void publish(const RgbdFrame& frame, const CameraModel& camera);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class CameraSubscriber {
 public:
  CameraSubscriber(Participant& participant, std::string camera);
  ~CameraSubscriber();
  /// The newest colour and depth images with the same stamp, as one frame (depth in metres),
  /// converted on this call; nullopt (with a logged reason) when none pairs up or it is malformed.
  std::optional<RgbdFrame> latest() const;
  std::optional<CameraModel> camera_model() const;  ///< from the latest CameraInfo
  std::size_t received_color() const;
  std::size_t received_depth() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What the policy side did with a command.
enum class SendStatus {
  kSent,
  kHeldStaleState,  ///< robot state older than the deadline: a hold went out instead
  kHeldNoState,     ///< no robot state yet: a hold went out instead
  kNoController,    ///< no trajectory subscriber matched: nothing was sent
  kHeldByCaller,    ///< the caller asked for a hold (hold()): one went out
};
const char* to_string(SendStatus s);

/// The policy side of the link with its watchdog: a trajectory goes out only while the robot
/// state is fresher than the deadline; otherwise a hold is published and the cause logged.
/// Commands are written in the background (WriteMode::kBackground): no call waits on the
/// network, so the watchdog keeps its deadline when the controller's process dies.
class PolicyLink {
 public:
  PolicyLink(Participant& participant, double deadline_s = 0.1, const Topics& topics = {});
  ~PolicyLink();
  /// `stamp_s`: the time on the clock of joint_states from which the trajectory's times count,
  /// the stamp of the state it was planned from (0: from receipt, as ROS does). The controller
  /// then skips what is already past on arrival instead of replaying it.
  SendStatus send(const Trajectory& trajectory, int stride = 10, double stamp_s = 0.0);
  SendStatus send_gripper(double width_m, double max_effort_n = 40.0);
  /// Publishes a hold (a trajectory without points) for `joint_names`, for `reason` (the
  /// caller's: a stale camera, a refused trajectory, shutdown); kNoController when none matched.
  SendStatus hold(const std::vector<std::string>& joint_names, const std::string& reason);
  const StateSubscriber& state() const;
  const std::string& last_reason() const;  ///< why the last command was held, or empty
  /// Commands replaced before they were written, because a write was blocked (trajectories,
  /// holds and gripper commands together).
  std::size_t superseded() const;
  double deadline_s() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Prints what arrives on any topic of the contract as JSON lines (`cavla bridge echo`). The type
/// is taken from discovery, so the topic's writer must exist.
class TopicEcho {
 public:
  using LineCallback = std::function<void(const std::string& json_line)>;
  /// Waits up to `discovery_timeout_s` for a writer of `ros_topic`; throws BridgeError when none
  /// appears or its type is not one of the contract's.
  TopicEcho(Participant& participant, const std::string& ros_topic, LineCallback on_line,
            double discovery_timeout_s = 5.0);
  ~TopicEcho();
  const std::string& type_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
