#pragma once
/// @file robot_model.hpp
/// RobotModel: kinematics (URDF through urdfdom and KDL), limits (YAML), collision capsules and
/// damped-least-squares IK. Another arm is another URDF + YAML pair.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cavla_common/types.hpp>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

/// Limits of an arm. Joint vectors have one entry per joint, in chain order.
struct Limits {
  // Joint space.
  Eigen::VectorXd position_min_rad;
  Eigen::VectorXd position_max_rad;
  Eigen::VectorXd velocity_rad_s;
  Eigen::VectorXd acceleration_rad_s2;
  Eigen::VectorXd jerk_rad_s3;
  // Cartesian, of the TCP.
  double cartesian_speed_m_s = 1.7;
  double cartesian_acceleration_m_s2 = 13.0;
  double cartesian_jerk_m_s3 = 6500.0;
  // The TCP must stay in this box of the base frame.
  Eigen::Vector3d workspace_min_m = Eigen::Vector3d::Constant(-1.0);
  Eigen::Vector3d workspace_max_m = Eigen::Vector3d::Constant(1.0);

  int num_joints() const { return static_cast<int>(position_min_rad.size()); }
  /// Throws WaypointsError naming the quantity, joint and value when a limit is <= 0, not
  /// finite, min >= max, or the vectors disagree in size.
  void validate() const;
};

/// A collision capsule: the segment a-b of a link, swept by a sphere of radius_m. Links off the
/// chain (the fingers) are expressed in the chain link they hang from, fingers fully open.
struct Capsule {
  std::string link;
  Eigen::Vector3d a_L;  ///< segment start in the frame of the chain link it moves with, m
  Eigen::Vector3d b_L;  ///< segment end, same frame, m
  double radius_m = 0.0;
  /// Mounted on the flange, after the chain's last joint (the hand and the fingers): the part
  /// that touches what it grasps.
  bool end_effector = false;
  /// A finger's travel from fully closed to fully open (its prismatic joint's axis times its
  /// upper limit), in the same frame, m; zero for every other link.
  Eigen::Vector3d opening_L = Eigen::Vector3d::Zero();
};

/// A capsule placed in the base frame for one configuration.
struct PlacedCapsule {
  Eigen::Vector3d a_B;
  Eigen::Vector3d b_B;
  double radius_m = 0.0;
};

enum class IkStatus {
  kSolved,        ///< within tolerance and within joint limits
  kNotConverged,  ///< no seed reached the tolerance: the pose is unreachable or too close to a singularity
};
const char* to_string(IkStatus s);

struct IkOptions {
  int max_iterations = 150;  ///< per seed
  int restarts = 8;          ///< random seeds tried after the given seed and the rest posture
  double damping = 0.02;     ///< DLS damping lambda
  double position_tolerance_m = 1e-5;
  double rotation_tolerance_rad = 1e-4;
  double nullspace_gain = 0.2;  ///< pull toward the rest posture, per iteration
  double max_step_rad = 0.3;    ///< largest joint change per iteration
  std::uint64_t seed = 0;       ///< for the random restarts
};

struct IkResult {
  IkStatus status = IkStatus::kNotConverged;
  Eigen::VectorXd q;  ///< the solution, or the best attempt when not converged
  double position_error_m = 0.0;
  double rotation_error_rad = 0.0;
  int iterations = 0;  ///< summed over seeds
};

/// Kinematics and limits of one arm.
///
/// @code
///   const auto robot = cavla::RobotModel::load("configs/robots/panda.yaml");
///   Eigen::Isometry3d X_BE = robot.forward_kinematics(robot.rest_posture());
///   X_BE.translation().z() -= 0.1;
///   const cavla::IkResult ik = robot.inverse_kinematics(X_BE, robot.rest_posture());
/// @endcode
class RobotModel {
 public:
  /// Loads the YAML (robot:, limits:, workspace:) and the URDF it names. Throws ConfigError on
  /// config problems and WaypointsError when the URDF and the config disagree.
  static RobotModel load(const std::string& yaml_path);

  RobotModel(const RobotModel&);
  RobotModel& operator=(const RobotModel&);
  RobotModel(RobotModel&&) noexcept;
  RobotModel& operator=(RobotModel&&) noexcept;
  ~RobotModel();

  const std::string& name() const;
  /// The URDF the kinematics came from, and the chain's ends in it.
  const std::string& urdf_path() const;
  const std::string& base_link() const;
  const std::string& tip_link() const;
  int num_joints() const;
  const std::vector<std::string>& joint_names() const;
  const Limits& limits() const;
  const Eigen::VectorXd& rest_posture() const;
  double gripper_max_width_m() const;

  /// X_BE: the TCP in the base frame.
  Eigen::Isometry3d forward_kinematics(const Eigen::VectorXd& q) const;
  /// Geometric Jacobian at the TCP in the base frame, rows [angular (3); linear (3)].
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian(const Eigen::VectorXd& q) const;
  /// Both at once (one kinematic pass).
  void kinematics(const Eigen::VectorXd& q, Eigen::Isometry3d& X_BE, Eigen::Matrix<double, 6, Eigen::Dynamic>& J) const;

  /// The collision capsules in their link frames.
  const std::vector<Capsule>& capsules() const;
  /// The capsules placed in the base frame for configuration q, the fingers at `opening` of
  /// their travel (1 fully open, 0 closed). Throws WaypointsError on a q of the wrong size or
  /// an opening outside [0, 1].
  std::vector<PlacedCapsule> placed_capsules(const Eigen::VectorXd& q, double opening = 1.0) const;

  /// Damped least squares with joint limits, null-space pull toward the rest posture, and
  /// restarts. Returns a status; never throws for an unreachable pose. Throws WaypointsError
  /// on a NaN target or a seed of the wrong size.
  IkResult inverse_kinematics(const Eigen::Isometry3d& X_BE_target, const Eigen::VectorXd& seed,
                              const IkOptions& options = {}) const;

  /// Whether q is within the position limits (with tolerance).
  bool within_position_limits(const Eigen::VectorXd& q, double tolerance_rad = 1e-9) const;

 private:
  struct Impl;
  explicit RobotModel(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Rotation error log(R_target * R^T) expressed in the base frame (rad).
Eigen::Vector3d rotation_error(const Eigen::Matrix3d& R_target, const Eigen::Matrix3d& R);

/// IK of each TCP target of `chunk`, chained from `q_start`: each solution seeds the next, with
/// no restarts (a restart could jump to another redundancy branch). A pose IK cannot reach
/// exactly keeps IK's nearest configuration.
std::vector<Eigen::VectorXd> chained_ik(const RobotModel& robot, const Eigen::VectorXd& q_start,
                                        const ActionChunk& chunk);

}  // namespace cavla
