#include <gtest/gtest.h>

#include <cavla_waypoints/bspline.hpp>
#include <random>

using cavla::CubicBSpline;

TEST(CubicBSpline, StartControlPointsReproduceTheStartStateExactly) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 2.0);
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::VectorXd q(7), dq(7), ddq(7);
    for (int i = 0; i < 7; ++i) {
      q(i) = n(rng);
      dq(i) = n(rng);
      ddq(i) = 5.0 * n(rng);
    }
    Eigen::MatrixXd c = Eigen::MatrixXd::Random(12, 7);
    c.topRows<3>() = CubicBSpline::start_control_points(q, dq, ddq, 0.05);
    const auto s = CubicBSpline(c, 0.05).evaluate(0.0);
    EXPECT_LT((s.position - q).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((s.velocity - dq).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((s.acceleration - ddq).cwiseAbs().maxCoeff(), 1e-11);
  }
}

TEST(CubicBSpline, DerivativesMatchFiniteDifferencesAndAccelerationIsContinuousAtKnots) {
  std::mt19937 rng(5);
  const Eigen::MatrixXd c = Eigen::MatrixXd::Random(10, 3);
  const CubicBSpline spline(c, 0.04);
  const double e = 1e-6;
  for (double t = 0.01; t < spline.duration_s() - 0.01; t += 0.013) {
    const auto s = spline.evaluate(t), a = spline.evaluate(t - e), b = spline.evaluate(t + e);
    EXPECT_LT((s.velocity - (b.position - a.position) / (2 * e)).norm(), 1e-6);
    EXPECT_LT((s.acceleration - (b.velocity - a.velocity) / (2 * e)).norm(), 1e-4);
  }
  for (int k = 1; k < spline.segments(); ++k) {
    const double t = k * 0.04;
    EXPECT_LT((spline.evaluate(t - 1e-12).acceleration - spline.evaluate(t + 1e-12).acceleration).norm(), 1e-6);
  }
}
