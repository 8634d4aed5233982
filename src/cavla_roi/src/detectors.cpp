#include "cavla_roi/detectors.hpp"

#include <cavla_depth/point_cloud.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace cavla {

namespace {

/// Adds `name` to found (with the pixels where inside(i) holds, row-major) or to missing.
template <class Inside>
void add_detection(Detections& out, const std::string& name, int width, int height, Inside inside) {
  Detection d{name, Mask(width, height, 1, 0), 0};
  for (std::size_t i = 0; i < d.mask.data.size(); ++i) {
    if (inside(i)) {
      d.mask.data[i] = 1;
      ++d.pixels;
    }
  }
  if (d.pixels == 0) {
    out.missing.push_back(name);
  } else {
    out.found.push_back(std::move(d));
  }
}

}  // namespace

SegmentationDetector::SegmentationDetector(std::vector<std::string> segment_names) : names_(std::move(segment_names)) {}

Detections SegmentationDetector::detect(const RgbdFrame& frame, const CameraModel& camera,
                                        const std::vector<std::string>& instances) {
  if (!frame.segmentation) throw RoiError("frame of camera '" + frame.camera + "' has no segmentation");
  const auto& seg = *frame.segmentation;
  if (seg.width != camera.width || seg.height != camera.height) {
    throw RoiError("segmentation is " + std::to_string(seg.width) + "x" + std::to_string(seg.height) + ", camera '" +
                   camera.name + "' is " + std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  std::map<std::string, int> id;
  for (std::size_t i = 0; i < names_.size(); ++i) id[names_[i]] = static_cast<int>(i);
  Detections out;
  for (const std::string& name : instances) {
    auto it = id.find(name);
    if (it == id.end()) {
      out.missing.push_back(name);
      out.warnings.push_back("'" + name + "' is not a body of the scene");
      continue;
    }
    const int id_of = it->second;
    add_detection(out, name, seg.width, seg.height, [&](std::size_t i) { return seg.data[i] == id_of; });
  }
  return out;
}

MaskFileDetector::MaskFileDetector(std::string pattern) : pattern_(std::move(pattern)) {
  if (pattern_.find("{instance}") == std::string::npos) {
    throw RoiError("mask file pattern '" + pattern_ + "' has no {instance}");
  }
}

std::string MaskFileDetector::path_of(const std::string& camera, const std::string& instance) const {
  char frame[16];
  std::snprintf(frame, sizeof frame, "%06d", frame_);
  std::string p = pattern_;
  for (const auto& [key, value] :
       {std::pair<std::string, std::string>{"{camera}", camera}, {"{instance}", instance}, {"{frame}", frame}}) {
    for (auto pos = p.find(key); pos != std::string::npos; pos = p.find(key)) p.replace(pos, key.size(), value);
  }
  return p;
}

Detections MaskFileDetector::detect(const RgbdFrame& frame, const CameraModel& camera,
                                    const std::vector<std::string>& instances) {
  Detections out;
  for (const std::string& name : instances) {
    const std::string path = path_of(frame.camera.empty() ? camera.name : frame.camera, name);
    if (!std::filesystem::is_regular_file(path)) {
      out.missing.push_back(name);
      continue;
    }
    const cv::Mat png = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (png.empty()) throw RoiError("mask file '" + path + "' is not a readable image");
    if (png.cols != camera.width || png.rows != camera.height) {
      throw RoiError("mask file '" + path + "' is " + std::to_string(png.cols) + "x" + std::to_string(png.rows) +
                     ", camera '" + camera.name + "' is " + std::to_string(camera.width) + "x" +
                     std::to_string(camera.height));
    }
    add_detection(out, name, png.cols, png.rows, [&](std::size_t i) {
      return png.at<std::uint8_t>(static_cast<int>(i / png.cols), static_cast<int>(i % png.cols)) > 127;
    });
  }
  return out;
}

Mask gripper_mask(const RobotModel& robot, const Eigen::VectorXd& q, const CameraModel& camera,
                  const std::vector<std::string>& links) {
  const auto& capsules = robot.capsules();
  const std::vector<PlacedCapsule> placed = robot.placed_capsules(q);
  for (const std::string& l : links) {
    if (std::none_of(capsules.begin(), capsules.end(), [&](const Capsule& c) { return c.link == l; })) {
      throw RoiError("the robot has no capsule on link '" + l + "'");
    }
  }
  Mask m(camera.width, camera.height, 1, 0);
  cv::Mat view(m.height, m.width, CV_8UC1, m.data.data());
  const Eigen::Isometry3d X_CB = camera.X_BC.inverse();
  for (std::size_t k = 0; k < capsules.size(); ++k) {
    if (std::find(links.begin(), links.end(), capsules[k].link) == links.end()) continue;
    const PlacedCapsule& c = placed[k];
    // Spheres along the segment, each drawn at its projected radius: the capsule's silhouette.
    const int samples = 16;
    for (int s = 0; s <= samples; ++s) {
      const Eigen::Vector3d p_C = X_CB * (c.a_B + (c.b_B - c.a_B) * (static_cast<double>(s) / samples));
      if (p_C.z() <= 1e-3) continue;  // behind the camera
      const Eigen::Vector2d uv = project_to_pixel(camera, p_C);
      const double r_px = 0.5 * (camera.fx + camera.fy) * c.radius_m / p_C.z();
      if (!uv.allFinite() || std::abs(uv.x()) > 1e5 || std::abs(uv.y()) > 1e5) continue;
      cv::circle(view, cv::Point2d(uv.x(), uv.y()), std::max(1, static_cast<int>(std::lround(r_px))), cv::Scalar(1),
                 cv::FILLED);
    }
  }
  return m;
}

}  // namespace cavla
