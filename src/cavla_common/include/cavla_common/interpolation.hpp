#pragma once
/// @file interpolation.hpp
/// Interpolation shared by every controller in the workspace (the bench's and the bridge's).

namespace cavla {

/// Quintic Hermite interpolation of one coordinate from (p0, v0, a0) at 0 to (p1, v1, a1) at T,
/// evaluated at s in [0, T]: exact in position, velocity and acceleration at both ends, as ROS's
/// joint_trajectory_controller interpolates points that carry all three.
void quintic_hermite(double p0, double v0, double a0, double p1, double v1, double a1, double T, double s, double& p,
                     double& v, double& a);

}  // namespace cavla
