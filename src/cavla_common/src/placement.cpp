#include "cavla_common/placement.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "cavla_common/errors.hpp"

namespace cavla {

Eigen::Vector2f free_spot_xy(const Eigen::Vector2f& centre_xy, const Eigen::Vector2f& half_extent_m,
                             const std::vector<Eigen::Vector2f>& taken_xy, double cell_m) {
  if (!(cell_m > 0.0) || !(half_extent_m.minCoeff() >= 0.0f)) {
    throw InvalidArgument("free_spot_xy: cell_m must be > 0 and the half extents >= 0; got " + std::to_string(cell_m) +
                          ", " + std::to_string(half_extent_m.x()) + " x " + std::to_string(half_extent_m.y()) + " m");
  }
  if (taken_xy.empty()) return centre_xy;
  const auto cell = static_cast<float>(cell_m);
  // At most a cell apart, with the outermost on the extent itself.
  const int nx = static_cast<int>(std::ceil(half_extent_m.x() / cell));
  const int ny = static_cast<int>(std::ceil(half_extent_m.y() / cell));
  const Eigen::Vector2f step(nx > 0 ? half_extent_m.x() / static_cast<float>(nx) : 0.0f,
                             ny > 0 ? half_extent_m.y() / static_cast<float>(ny) : 0.0f);
  std::vector<std::pair<Eigen::Vector2f, float>> candidates;  // with their clearance, m
  float most = 0.0f;
  for (int i = -nx; i <= nx; ++i) {
    for (int j = -ny; j <= ny; ++j) {
      const Eigen::Vector2f p =
          centre_xy + step.cwiseProduct(Eigen::Vector2f(static_cast<float>(i), static_cast<float>(j)));
      float nearest = std::numeric_limits<float>::max();
      for (const Eigen::Vector2f& t : taken_xy) nearest = std::min(nearest, (p - t).squaredNorm());
      candidates.emplace_back(p, std::sqrt(nearest));
      most = std::max(most, candidates.back().second);
    }
  }
  Eigen::Vector2f best = centre_xy;
  float best_offset = std::numeric_limits<float>::max();
  for (const auto& [p, clearance] : candidates) {
    if (clearance < most - 0.5f * cell || (p - centre_xy).norm() >= best_offset) continue;
    best = p;
    best_offset = (p - centre_xy).norm();
  }
  return best;
}

}  // namespace cavla
