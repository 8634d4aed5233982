#pragma once
/// @file bspline.hpp
/// A uniform cubic B-spline in any number of coordinates: the interpolation of the smoother.
///
/// Why cubic B-splines: position, velocity and acceleration are continuous everywhere (C2),
/// jerk is constant on each knot interval, and every derivative is again a B-spline whose
/// control points are scaled differences of these. The convex-hull property then turns joint
/// position, velocity, acceleration and jerk limits into linear bounds on control points that
/// hold provably between knots, not only on a sampled grid (acceleration and jerk bounds are
/// exact, position and velocity bounds conservative).

#include <Eigen/Core>

namespace cavla {

/// The value and first three derivatives of a spline at one time.
struct SplineState {
  Eigen::VectorXd position;      ///< coordinate units (rad in joint space)
  Eigen::VectorXd velocity;      ///< per s
  Eigen::VectorXd acceleration;  ///< per s^2
  Eigen::VectorXd jerk;          ///< per s^3 (constant on a knot interval; right limit at knots)
};

/// q(t) = sum_i B_i(t / h) c_i for t in [0, S h], with control points c_0 .. c_{S+2} (rows).
class CubicBSpline {
 public:
  CubicBSpline() = default;
  /// `control_points` is (S + 3) x dim; knot spacing h in s.
  CubicBSpline(Eigen::MatrixXd control_points, double knot_spacing_s);

  int segments() const { return static_cast<int>(control_points_.rows()) - 3; }
  int dim() const { return static_cast<int>(control_points_.cols()); }
  double knot_spacing_s() const { return h_; }
  double duration_s() const { return h_ * segments(); }
  const Eigen::MatrixXd& control_points() const { return control_points_; }

  /// State at time t, clamped to [0, duration].
  SplineState evaluate(double t_s) const;

  /// Basis weights of the 4 control points active at t, for derivative order 0..3, and the
  /// index of the first of them. Weights include the 1/h^order factor.
  static void basis(double t_s, double h, int segments, int order, int& first, double w[4]);

  /// The three leading control points that give exactly (q, dq, ddq) at t = 0.
  static Eigen::Matrix<double, 3, Eigen::Dynamic> start_control_points(const Eigen::VectorXd& q,
                                                                       const Eigen::VectorXd& dq,
                                                                       const Eigen::VectorXd& ddq, double h);

 private:
  Eigen::MatrixXd control_points_;
  double h_ = 0.0;
};

}  // namespace cavla
