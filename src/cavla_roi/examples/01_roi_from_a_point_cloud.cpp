// The ROI of one RGB-D frame, from the point cloud alone: a ketchup bottle standing on a table,
// seen by a camera 0.8 m above it looking down. The frame is drawn here (ray-cast), so the
// example needs no simulator; a real camera's frame goes through the same calls.
#include <cavla_common/rotation.hpp>
#include <cavla_roi/cloud_detector.hpp>
#include <cstdio>

int main() {
  // A 128 x 128 camera over the table (z = 0 in the base frame), looking straight down.
  cavla::CameraModel camera = cavla::CameraModel::from_fovy("overhead", 128, 128, 60.0);
  camera.X_BC = cavla::look_at({0.5, 0.0, 0.8}, {0.5, 0.0, 0.0}, Eigen::Vector3d::UnitX());

  // The frame: brown table everywhere, and the 6 x 4 x 15 cm red box of the catalog's ketchup.
  cavla::RgbdFrame frame;
  frame.camera = camera.name;
  frame.rgb = cavla::Image<std::uint8_t>(128, 128, 3);
  frame.depth = cavla::Image<float>(128, 128, 1);
  const Eigen::Vector3d eye = camera.X_BC.translation();
  for (int v = 0; v < 128; ++v) {
    for (int u = 0; u < 128; ++u) {
      const Eigen::Vector3d ray_B =
          camera.X_BC.linear() * Eigen::Vector3d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
      const Eigen::Vector3d top = eye + ray_B * ((0.15 - eye.z()) / ray_B.z());  // the box's top face
      const bool on_box = std::abs(top.x() - 0.5) <= 0.03 && std::abs(top.y()) <= 0.02;
      const double z = on_box ? eye.z() - 0.15 : eye.z();  // depth along the optical axis (straight down)
      frame.depth.at(v, u) = static_cast<float>(z);
      const std::uint8_t table[3] = {158, 128, 92}, ketchup[3] = {217, 26, 26};
      for (int c = 0; c < 3; ++c) frame.rgb.at(v, u, c) = on_box ? ketchup[c] : table[c];
    }
  }

  // Detect it among the catalog's types, and make the ROI on an 8 x 8 patch grid.
  cavla::PointCloudDetector detector(cavla::AppearanceCatalog::load(CAVLA_CONFIG_DIR "/sim/objects.yaml"));
  const cavla::Detections found = detector.detect(frame, camera, {"ketchup_1"});
  for (const auto& w : found.warnings) std::printf("warning: %s\n", w.c_str());
  if (found.found.empty()) {
    std::printf("ketchup_1 was not found\n");
    return 1;
  }
  const cavla::Detection& ketchup = found.found.front();
  const auto plane = detector.table_plane();
  std::printf("table plane: %.3f x + %.3f y + %.3f z + %.3f = 0\n", (*plane)[0], (*plane)[1], (*plane)[2], (*plane)[3]);
  std::printf("%s: %zu pixels, among %zu clusters above the table\n", ketchup.instance.c_str(), ketchup.pixels,
              detector.clusters().size());
  const cavla::RoiMask roi = cavla::make_roi_mask(128, 128, {&ketchup.mask});
  std::printf("ROI: %s, %.1f%% of the image; patch weights:\n", cavla::to_string(roi.coverage), 100.0 * roi.fraction);
  for (int r = 0; r < roi.patch_weights.rows(); ++r) {
    for (int c = 0; c < roi.patch_weights.cols(); ++c) std::printf(" %.2f", roi.patch_weights(r, c));
    std::printf("\n");
  }
  return 0;
}
