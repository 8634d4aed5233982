#pragma once
// The models the tests train: small enough for seconds, every part of the real one present.

#include <algorithm>
#include <cavla_core/policy_config.hpp>

namespace cavla::testing {

/// Width 32, two fusion layers, K = 4; the patch grid, the wrist grid and the points per camera
/// follow the image size (64: 4 x 4, 2 x 2, 32 points; 32: 2 x 2, 1 x 1, 16 points).
inline ModelOptions tiny_model(int image_size = 64) {
  ModelOptions o;
  o.width = 32;
  o.heads = 2;
  o.fusion_layers = 2;
  o.text_layers = 1;
  o.ffn = 64;
  o.max_text_tokens = 40;
  o.chunk = 4;
  o.image_size = image_size;
  o.static_grid = image_size / 16;
  o.wrist_grid = std::max(1, o.static_grid / 2);
  o.vision_channels = {8, 16, 16, 32};
  o.depth_points = image_size / 2;
  return o;
}

}  // namespace cavla::testing
