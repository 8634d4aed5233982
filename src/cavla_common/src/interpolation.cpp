#include "cavla_common/interpolation.hpp"

namespace cavla {

void quintic_hermite(double p0, double v0, double a0, double p1, double v1, double a1, double T, double s, double& p,
                     double& v, double& a) {
  const double T2 = T * T;
  const double h = p1 - p0;
  const double c3 = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T2 * T);
  const double c4 = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T2 * T2);
  const double c5 = (12 * h - 6 * (v1 + v0) * T + (a1 - a0) * T2) / (2 * T2 * T2 * T);
  p = p0 + s * (v0 + s * (0.5 * a0 + s * (c3 + s * (c4 + s * c5))));
  v = v0 + s * (a0 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)));
  a = a0 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5));
}

}  // namespace cavla
