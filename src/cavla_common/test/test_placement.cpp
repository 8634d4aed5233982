#include <gtest/gtest.h>

#include <cavla_common/errors.hpp>
#include <cavla_common/placement.hpp>
#include <random>

namespace {

float clearance(const Eigen::Vector2f& p, const std::vector<Eigen::Vector2f>& taken) {
  float d = 1e9f;
  for (const auto& t : taken) d = std::min(d, (p - t).norm());
  return d;
}

}  // namespace

TEST(FreeSpot, IsTheCentreOfAnEmptyPlace) {
  const Eigen::Vector2f c(0.3f, -0.2f);
  EXPECT_EQ(cavla::free_spot_xy(c, Eigen::Vector2f(0.06f, 0.06f), {}, 0.01), c);
}

TEST(FreeSpot, TakesTheMiddleOfTheEdgeAwayFromAnObjectOnOneSide) {
  // A bar across the place's lower half in y: every spot of the top edge is as clear, and its
  // middle is the one nearest the centre.
  const Eigen::Vector2f c(0.0f, 0.0f);
  std::vector<Eigen::Vector2f> taken;
  for (float x = -0.07f; x <= 0.07f; x += 0.005f) taken.emplace_back(x, -0.02f);
  const Eigen::Vector2f p = cavla::free_spot_xy(c, Eigen::Vector2f(0.06f, 0.06f), taken, 0.01);
  EXPECT_NEAR(p.x(), 0.0f, 1e-6f);
  EXPECT_NEAR(p.y(), 0.06f, 1e-6f);
}

TEST(FreeSpot, StaysOnTheGridAndIsAmongTheClearestInARandomSweep) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.08f, 0.08f);
  const Eigen::Vector2f c(0.1f, 0.2f), half(0.06f, 0.05f);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<Eigen::Vector2f> taken;
    for (int k = 0; k < 1 + trial % 5; ++k) taken.push_back(c + Eigen::Vector2f(u(rng), u(rng)));
    const Eigen::Vector2f p = cavla::free_spot_xy(c, half, taken, 0.01);
    ASSERT_TRUE(((p - c).cwiseAbs().array() <= half.array() + 1e-6f).all()) << "trial " << trial;
    // No spot of a finer grid is clearer by more than a cell and a half.
    float best = 0.0f;
    for (float x = -half.x(); x <= half.x() + 1e-6f; x += 0.002f) {
      for (float y = -half.y(); y <= half.y() + 1e-6f; y += 0.002f) {
        best = std::max(best, clearance(c + Eigen::Vector2f(x, y), taken));
      }
    }
    EXPECT_GE(clearance(p, taken), best - 0.015f) << "trial " << trial;
  }
}

TEST(FreeSpot, ThrowsOnANonPositiveCellOrANegativeExtent) {
  const std::vector<Eigen::Vector2f> taken{Eigen::Vector2f::Zero()};
  EXPECT_THROW(cavla::free_spot_xy(Eigen::Vector2f::Zero(), Eigen::Vector2f(0.05f, 0.05f), taken, 0.0),
               cavla::InvalidArgument);
  EXPECT_THROW(cavla::free_spot_xy(Eigen::Vector2f::Zero(), Eigen::Vector2f(-0.01f, 0.05f), taken, 0.01),
               cavla::InvalidArgument);
}
