#pragma once
/// @file types.hpp
/// The central data types shared by every package (see the design brief, "Central types").
/// Frames follow Drake's monogram notation: X_BE is the pose of frame E (end effector) in
/// frame B (robot base); camera frames C follow OpenCV (x right, y down, z forward).
/// Units are SI.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

using Vector6d = Eigen::Matrix<double, 6, 1>;

/// A pinhole RGB-D camera: intrinsics, image size, pose and depth range.
struct CameraModel {
  std::string name;  ///< e.g. "agentview", "eye_in_hand"; also the topic and HDF5 key prefix

  // Image and intrinsics.
  int width = 0;    ///< pixels
  int height = 0;   ///< pixels
  double fx = 0.0;  ///< focal length along u, pixels
  double fy = 0.0;  ///< focal length along v, pixels
  double cx = 0.0;  ///< principal point u, pixels
  double cy = 0.0;  ///< principal point v, pixels

  // Extrinsics.
  /// Pose of the camera in the robot base frame. For a wrist camera this is the pose at the
  /// moment of the frame; update it with `X_BE * X_EC`.
  Eigen::Isometry3d X_BC = Eigen::Isometry3d::Identity();
  /// Set for a camera mounted on the end effector: its pose in the end-effector frame.
  std::optional<Eigen::Isometry3d> X_EC;

  // Depth range: readings outside [min, max] are invalid.
  double depth_min_m = 0.05;  ///< m
  double depth_max_m = 5.0;   ///< m

  /// Throws InvalidArgument naming the camera and field when any value is not finite or out of
  /// range (non-positive size or focal length, depth_min >= depth_max, non-rigid pose).
  void validate() const;

  /// The same camera with the image resized to `new_width` x `new_height` (intrinsics scaled).
  CameraModel resized(int new_width, int new_height) const;

  /// The same camera cropped to the window starting at pixel (u0, v0) of the given size.
  CameraModel cropped(int u0, int v0, int crop_width, int crop_height) const;

  /// Intrinsics from a vertical field of view (as MuJoCo cameras define them), square pixels,
  /// principal point at the image centre.
  static CameraModel from_fovy(const std::string& name, int width, int height, double fovy_deg);

  /// Vertical field of view in degrees.
  double fovy_deg() const;
};

/// A dense image with `channels` interleaved values per pixel, row-major.
template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<T> data;  ///< size width * height * channels

  Image() = default;
  Image(int w, int h, int c, T fill = T{})
      : width(w), height(h), channels(c), data(static_cast<size_t>(w) * h * c, fill) {}
  T& at(int v, int u, int c = 0) { return data[(static_cast<size_t>(v) * width + u) * channels + c]; }
  const T& at(int v, int u, int c = 0) const { return data[(static_cast<size_t>(v) * width + u) * channels + c]; }
  bool empty() const { return data.empty(); }
};

/// One synchronized RGB-D frame of one camera.
struct RgbdFrame {
  double stamp_s = 0.0;                             ///< s
  std::string camera;                               ///< CameraModel::name
  Image<std::uint8_t> rgb;                          ///< H x W x 3
  Image<float> depth;                               ///< H x W, metres; 0 or NaN = invalid
  std::optional<Image<std::int32_t>> segmentation;  ///< H x W object ids
};

/// The measured state of the arm.
struct RobotState {
  double stamp_s = 0.0;                                    ///< s
  Eigen::VectorXd q;                                       ///< joint positions, rad (7 for the Panda)
  Eigen::VectorXd dq;                                      ///< joint velocities, rad/s
  Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();  ///< end effector (TCP) in base
  Vector6d V_BE = Vector6d::Zero();                        ///< EE twist in base: [angular rad/s; linear m/s]
  double gripper_width_m = 0.0;                            ///< distance between the fingers, m
};

/// One SE(3) end-effector target of an action chunk.
struct Waypoint {
  double time_from_start_s = 0.0;                          ///< s, relative to the chunk's start
  Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();  ///< target TCP pose in base
  double gripper = 0.0;                                    ///< 0 = open, 1 = closed

  /// A waypoint from a row [x y z qw qx qy qz gripper] (the HDF5 `waypoints` layout).
  /// The quaternion goes through checked_unit_quaternion; `what` names the row in errors.
  static Waypoint from_row(const Eigen::Ref<const Eigen::VectorXd>& row, double time_from_start_s,
                           const std::string& what);
  /// The row [x y z qw qx qy qz gripper], with w >= 0.
  Eigen::Matrix<double, 8, 1> to_row() const;
};

/// K waypoints at a fixed period: what the policy emits per step.
struct ActionChunk {
  double period_s = 0.05;           ///< s between waypoints (20 Hz policy by default)
  std::vector<Waypoint> waypoints;  ///< K, times 1..K * period_s

  /// A chunk from K rows of [x y z qw qx qy qz gripper]; errors name the row index.
  static ActionChunk from_rows(const Eigen::Ref<const Eigen::MatrixXd>& rows, double period_s);
  /// Throws InvalidArgument when times are not increasing, a pose is not finite, or a gripper
  /// value is outside [0, 1].
  void validate() const;
};

/// One sample of a dense trajectory.
struct TrajectorySample {
  double t_s = 0.0;     ///< time from the trajectory start, s
  Eigen::VectorXd q;    ///< rad
  Eigen::VectorXd dq;   ///< rad/s
  Eigen::VectorXd ddq;  ///< rad/s^2
  Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
  Vector6d V_BE = Vector6d::Zero();  ///< [angular rad/s; linear m/s]
  double gripper = 0.0;              ///< 0 = open, 1 = closed
};

/// A point of a ROS trajectory_msgs/JointTrajectory, without ROS types.
struct JointTrajectoryPoint {
  std::vector<double> positions;      ///< rad
  std::vector<double> velocities;     ///< rad/s
  std::vector<double> accelerations;  ///< rad/s^2
  double time_from_start_s = 0.0;     ///< s
};

/// Dense samples at the controller rate (1 kHz by default).
struct Trajectory {
  double sample_period_s = 0.001;        ///< s
  std::vector<std::string> joint_names;  ///< one per entry of q
  std::vector<TrajectorySample> samples;

  double duration_s() const { return samples.empty() ? 0.0 : samples.back().t_s; }
  /// What is left from `elapsed_s` on, re-timed to start at 0: the samples from the last one at
  /// or before elapsed_s (always at least the final sample). Re-sending it keeps a controller's
  /// watchdog fed without changing the motion (open-loop execution does this every step).
  Trajectory remainder(double elapsed_s) const;
  /// The indices of every `stride`-th sample and always the last one (stride >= 1).
  std::vector<std::size_t> point_indices(int stride) const;
  /// Every `stride`-th sample (and always the last one) as JointTrajectory points.
  std::vector<JointTrajectoryPoint> to_joint_trajectory_points(int stride = 1) const;
  /// Throws InvalidArgument naming the sample index when times are not increasing or a value
  /// is not finite or sizes disagree with joint_names.
  void validate() const;
};

}  // namespace cavla
