#pragma once
/// @file placement.hpp
/// Where there is room to set an object down on a flat place. The policy's place token
/// (cavla_roi's free_place_B, from the masks the loop sees) and the bench's scripted expert
/// (from the scene's ground truth) pick the spot with this one rule, so that the demos put an
/// object where the token the policy is trained on says.

#include <Eigen/Core>
#include <vector>

namespace cavla {

/// The rule's defaults, shared by both callers: candidates at most 1 cm apart, 1 cm inside the
/// place's edge; an object stands on the place when its points lie within 1 cm of its extent.
constexpr double kFreeSpotCellM = 0.01;
constexpr double kFreeSpotMarginM = 0.01;
constexpr double kOnPlaceM = 0.01;

/// The spot of a grid centred on `centre_xy` (m), out to `half_extent_m` on each side with
/// spacing at most `cell_m`, farthest from every point of `taken_xy`; of the spots within half a
/// cell of the farthest, the one nearest `centre_xy` (the middle of an edge rather than a corner
/// a few millimetres clearer). `centre_xy` itself when `taken_xy` is empty. Throws
/// InvalidArgument when `cell_m` is not positive or a half extent is negative.
Eigen::Vector2f free_spot_xy(const Eigen::Vector2f& centre_xy, const Eigen::Vector2f& half_extent_m,
                             const std::vector<Eigen::Vector2f>& taken_xy, double cell_m);

}  // namespace cavla
