#pragma once
/// @file masks.hpp
/// Binary masks, the ROI mask M (entity masks and the gripper's, dilated) and its per-patch
/// weights on the vision encoder's token grid: what Pool(v, M) reads.
///
/// @code
///   cavla::RoiOptions options;                        // dilation 4 px, 8 x 8 patches
///   const cavla::RoiMask roi = cavla::make_roi_mask(128, 128, {&ketchup, &basket, &gripper}, options);
///   // roi.patch_weights: 8 x 8 in [0, 1]; roi.coverage says when it is empty or everything
/// @endcode

#include <Eigen/Core>
#include <cavla_common/placement.hpp>
#include <cavla_common/types.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

/// H x W, 1 inside and 0 outside.
using Mask = Image<std::uint8_t>;

struct RoiOptions {
  int dilation_px = 4;  ///< grows the union by this many pixels (a square structuring element)
  int grid_rows = 8;    ///< the vision encoder's patch grid
  int grid_cols = 8;
};

enum class RoiCoverage {
  kPartial,  ///< some of the image
  kEmpty,    ///< nothing was found: the mask is the whole image, and a warning says so
  kFull,     ///< the found parts cover the whole image
};
const char* to_string(RoiCoverage c);

struct RoiMask {
  Mask mask;                      ///< H x W
  Eigen::MatrixXf patch_weights;  ///< grid_rows x grid_cols: the covered share of each patch
  RoiCoverage coverage = RoiCoverage::kPartial;
  double fraction = 0.0;  ///< covered share of the image
  std::vector<std::string> warnings;
};

/// The union of `parts` (each width x height; null entries are skipped), dilated, with its
/// patch weights. Throws RoiError naming both sizes when a part has another size, or on bad
/// options.
RoiMask make_roi_mask(int width, int height, const std::vector<const Mask*>& parts, const RoiOptions& options = {});

/// The covered share of each cell of a rows x cols grid (cells split the image evenly).
Eigen::MatrixXf patch_weights(const Mask& mask, int rows, int cols);

/// Intersection over union; 1 when both are empty. Throws RoiError on a size mismatch.
double iou(const Mask& a, const Mask& b);

/// Where `mask` is in 3-D: the mean of its pixels' points (those with valid depth in `depth`),
/// in the base frame through the camera's X_BC, m. None when no pixel of the mask has depth.
/// Throws RoiError when the mask, the depth image and the camera differ in size. What entity
/// tokens read before mask_top_centre_B (ModelOptions::entity_position "mean").
std::optional<Eigen::Vector3f> mask_centroid_B(const Image<float>& depth, const CameraModel& camera, const Mask& mask);

/// mask_top_centre_B's band below the top, m.
inline constexpr float kTopBandM = 0.005f;

/// Where the object of `mask` stands in 3-D, base frame (through the camera's X_BC), m: the
/// centre of its top face. z is the top's height, the 90th percentile of the heights of the
/// mask's points (those with valid depth); x and y are the mean of the points within
/// `top_band_m` below it. A camera sees an object's side as well as its top, and the mean of
/// every point sits a radius' worth towards the camera (1.5-2.5 cm for the bench's objects at
/// the static camera's 47 deg); the top face of an upright box or cylinder is centred on its
/// axis wherever the camera stands. A flat mask (an area on the table) is its mean. None when
/// no pixel of the mask has depth. Throws RoiError when the mask, the depth image and the
/// camera differ in size, or on a negative band.
std::optional<Eigen::Vector3f> mask_top_centre_B(const Image<float>& depth, const CameraModel& camera, const Mask& mask,
                                                 float top_band_m = kTopBandM);

/// How free_place_B looks for room.
struct FreePlaceOptions {
  double cell_m = kFreeSpotCellM;      ///< spacing of the candidate spots at most, m
  double margin_m = kFreeSpotMarginM;  ///< a spot stays this far inside the place's edge, m
  double flat_m = 0.01;                ///< a place whose heights span more (10th to 90th percentile) is not flat, m
};

/// Where to set an object down on the place of `place` (a flat area on the table), base frame,
/// m: its centre (mask_top_centre_B), or, when points of `occupants` (the masks of other
/// objects; null entries are skipped) stand on it (within 1 cm of its extent), the spot of a grid
/// over its extent, `margin_m` inside its edge, farthest from every such point; of the spots
/// within half a cell of the farthest, the one nearest the centre. A place that is not flat (a
/// basket) is its top's centre. The policy's place token reads it: a second object goes beside
/// the first, not onto it. None when no pixel of `place` has depth. Throws RoiError on a size
/// mismatch or bad options.
std::optional<Eigen::Vector3f> free_place_B(const Image<float>& depth, const CameraModel& camera, const Mask& place,
                                            const std::vector<const Mask*>& occupants,
                                            const FreePlaceOptions& options = {});

/// Pixels set in `m`.
std::size_t count(const Mask& m);

}  // namespace cavla
