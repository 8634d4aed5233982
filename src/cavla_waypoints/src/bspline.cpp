#include "cavla_waypoints/bspline.hpp"

#include <algorithm>
#include <cmath>

#include "cavla_waypoints/errors.hpp"

namespace cavla {

CubicBSpline::CubicBSpline(Eigen::MatrixXd control_points, double knot_spacing_s)
    : control_points_(std::move(control_points)), h_(knot_spacing_s) {
  if (control_points_.rows() < 4) throw WaypointsError("CubicBSpline: needs at least 4 control points");
  if (!(h_ > 0.0) || !std::isfinite(h_)) throw WaypointsError("CubicBSpline: knot spacing must be > 0");
}

void CubicBSpline::basis(double t_s, double h, int segments, int order, int& first, double w[4]) {
  const double u = std::clamp(t_s / h, 0.0, static_cast<double>(segments));
  const int s = std::min(static_cast<int>(std::floor(u)), segments - 1);
  const double t = u - s, m = 1.0 - t;
  first = s;
  switch (order) {
    case 0:
      w[0] = m * m * m / 6.0;
      w[1] = (3.0 * t * t * t - 6.0 * t * t + 4.0) / 6.0;
      w[2] = (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0) / 6.0;
      w[3] = t * t * t / 6.0;
      return;
    case 1:
      w[0] = -0.5 * m * m / h;
      w[1] = (1.5 * t * t - 2.0 * t) / h;
      w[2] = (-1.5 * t * t + t + 0.5) / h;
      w[3] = 0.5 * t * t / h;
      return;
    case 2:
      w[0] = m / (h * h);
      w[1] = (3.0 * t - 2.0) / (h * h);
      w[2] = (1.0 - 3.0 * t) / (h * h);
      w[3] = t / (h * h);
      return;
    default: {
      const double h3 = h * h * h;
      w[0] = -1.0 / h3;
      w[1] = 3.0 / h3;
      w[2] = -3.0 / h3;
      w[3] = 1.0 / h3;
    }
  }
}

SplineState CubicBSpline::evaluate(double t_s) const {
  SplineState s;
  Eigen::VectorXd* out[4] = {&s.position, &s.velocity, &s.acceleration, &s.jerk};
  for (int order = 0; order < 4; ++order) {
    int first;
    double w[4];
    basis(t_s, h_, segments(), order, first, w);
    *out[order] = (w[0] * control_points_.row(first) + w[1] * control_points_.row(first + 1) +
                   w[2] * control_points_.row(first + 2) + w[3] * control_points_.row(first + 3))
                      .transpose();
  }
  return s;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> CubicBSpline::start_control_points(const Eigen::VectorXd& q,
                                                                            const Eigen::VectorXd& dq,
                                                                            const Eigen::VectorXd& ddq, double h) {
  // From q = (c0 + 4 c1 + c2) / 6, dq = (c2 - c0) / 2h, ddq = (c0 - 2 c1 + c2) / h^2.
  Eigen::Matrix<double, 3, Eigen::Dynamic> c(3, q.size());
  const Eigen::VectorXd mid = q - h * h * ddq / 6.0;
  c.row(0) = (mid - h * dq + 0.5 * h * h * ddq).transpose();
  c.row(1) = mid.transpose();
  c.row(2) = (mid + h * dq + 0.5 * h * h * ddq).transpose();
  return c;
}

}  // namespace cavla
