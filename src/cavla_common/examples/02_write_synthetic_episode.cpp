// 02: write a small, fully synthetic pick-and-place episode in the workspace's HDF5 layout.
//
// A free-flying parallel gripper (no arm, so there are no joint states) picks a red box and
// places it on a green area of a table. Both cameras of the camera config are ray-cast
// analytically, so the depth is exact metric Z in each camera's frame and the segmentation is
// exact. This is the bundled episode of test_data/ until the MuJoCo bench records real ones:
//   cavla_common_02_write_synthetic_episode configs/cameras/tabletop.yaml OUT.hdf5 [SEED] [SIZE]
#include <cavla_common/config.hpp>
#include <cavla_common/episode.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_common/rotation.hpp>
#include <cmath>
#include <iostream>
#include <random>

namespace {

using Eigen::Vector3d;

struct Box {
  Vector3d center, half;
  Vector3d rgb;
  int id;
};

// Ray-box intersection (slab method); returns the ray parameter and the outward normal.
bool hit_box(const Box& b, const Vector3d& o, const Vector3d& d, double& t, Vector3d& n) {
  double t0 = -1e30, t1 = 1e30;
  int axis = -1;
  double sign = 1.0;
  for (int i = 0; i < 3; ++i) {
    const double lo = b.center[i] - b.half[i], hi = b.center[i] + b.half[i];
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < lo || o[i] > hi) return false;
      continue;
    }
    double a = (lo - o[i]) / d[i], c = (hi - o[i]) / d[i];
    const double s = a < c ? -1.0 : 1.0;
    if (a > c) std::swap(a, c);
    if (a > t0) {
      t0 = a;
      axis = i;
      sign = s;
    }
    t1 = std::min(t1, c);
  }
  if (t0 > t1 || t0 <= 0.0 || axis < 0) return false;
  t = t0;
  n = Vector3d::Zero();
  n[axis] = sign;
  return true;
}

// Minimum-jerk blend between a and b for s in [0, 1].
Vector3d min_jerk(const Vector3d& a, const Vector3d& b, double s) {
  const double h = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
  return a + h * (b - a);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: " << argv[0] << " CAMERAS.yaml OUT.hdf5 [SEED] [IMAGE_SIZE]\n";
    return 2;
  }
  try {
    const unsigned seed = argc > 3 ? static_cast<unsigned>(std::stoul(argv[3])) : 7u;
    const int size = argc > 4 ? std::stoi(argv[4]) : 64;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(-0.03, 0.03);

    std::vector<cavla::CameraModel> cameras;
    for (const auto& c : cavla::load_cameras(argv[1])) cameras.push_back(c.resized(size, size));

    const Vector3d object_start(0.55 + jitter(rng), -0.12 + jitter(rng), 0.06);
    const Vector3d area_center(0.55 + jitter(rng), 0.15 + jitter(rng), 0.0);
    const Vector3d object_half(0.025, 0.025, 0.06);
    const Vector3d home(0.45, 0.0, 0.35);
    const Vector3d grasp = object_start + Vector3d(0, 0, 0.02);
    const Vector3d above_grasp = grasp + Vector3d(0, 0, 0.15);
    const Vector3d place = area_center + Vector3d(0, 0, object_half.z() + 0.02 + 0.002);
    const Vector3d above_place = place + Vector3d(0, 0, 0.15);

    // Keyframes: (position, gripper closed?, steps to reach it at the 20 Hz policy rate).
    struct Key {
      Vector3d p;
      bool closed;
      int steps;
    };
    // Durations keep the TCP's peak acceleration near 2 m/s^2, which the Panda's joint limits allow.
    const std::vector<Key> keys = {{home, false, 1},  {above_grasp, false, 18}, {grasp, false, 12},
                                   {grasp, true, 6},  {above_grasp, true, 12},  {above_place, true, 18},
                                   {place, true, 12}, {place, false, 6},        {above_place, false, 12}};
    const Eigen::Quaterniond q_down(0.0, 1.0, 0.0, 0.0);  // TCP z axis pointing down
    const double open_width_m = 0.08, grasp_width_m = 2 * object_half.x();

    std::vector<Vector3d> positions;
    std::vector<double> widths;
    std::vector<bool> carrying;
    double width = open_width_m;
    for (size_t k = 1; k < keys.size(); ++k) {
      for (int s = 1; s <= keys[k].steps; ++s) {
        const double u = static_cast<double>(s) / keys[k].steps;
        positions.push_back(min_jerk(keys[k - 1].p, keys[k].p, u));
        const double target_width = keys[k].closed ? grasp_width_m : open_width_m;
        const double start_width = keys[k - 1].closed ? grasp_width_m : open_width_m;
        width = start_width + (target_width - start_width) * u;
        widths.push_back(width);
        carrying.push_back(keys[k].closed && keys[k - 1].closed);
      }
    }
    const auto T = static_cast<Eigen::Index>(positions.size());

    cavla::Episode e;
    e.name = "demo_0";
    e.seed = seed;
    cavla::resize_steps(e, T, 0);  // a free-flying gripper: no joint states
    for (const auto& c : cameras) {
      e.rgb[c.name] = {{static_cast<size_t>(T), static_cast<size_t>(size), static_cast<size_t>(size), 3}, {}};
      e.depth[c.name] = {{static_cast<size_t>(T), static_cast<size_t>(size), static_cast<size_t>(size)}, {}};
      e.segmentation[c.name] = {{static_cast<size_t>(T), static_cast<size_t>(size), static_cast<size_t>(size)}, {}};
    }

    Vector3d object = object_start;
    const Vector3d light = Vector3d(0.3, 0.2, 1.0).normalized();
    for (Eigen::Index t = 0; t < T; ++t) {
      const Vector3d p = positions[static_cast<size_t>(t)];
      const double w = widths[static_cast<size_t>(t)];
      if (carrying[static_cast<size_t>(t)]) object = p - Vector3d(0, 0, 0.02);
      const bool closed =
          t + 1 < T ? widths[static_cast<size_t>(t + 1)] < w - 1e-6 || carrying[static_cast<size_t>(t)] : false;
      Eigen::Isometry3d X_BE = Eigen::Isometry3d::Identity();
      X_BE.linear() = q_down.toRotationMatrix();
      X_BE.translation() = p;
      cavla::set_step(e, t, X_BE, Eigen::Vector2d(0.5 * w, -0.5 * w), closed ? 1.0 : 0.0);

      const std::vector<Box> boxes = {
          {object, object_half, {0.8, 0.1, 0.1}, 1},
          {p + Vector3d(0, 0.5 * w + 0.008, 0.0), {0.01, 0.008, 0.025}, {0.2, 0.2, 0.25}, 3},
          {p + Vector3d(0, -0.5 * w - 0.008, 0.0), {0.01, 0.008, 0.025}, {0.2, 0.2, 0.25}, 3},
          {p + Vector3d(0, 0, 0.04), {0.02, 0.5 * w + 0.016, 0.015}, {0.3, 0.3, 0.35}, 3},
      };
      for (const auto& cam0 : cameras) {
        const cavla::CameraModel cam = [&] {
          cavla::CameraModel c = cam0;
          if (c.X_EC) c.X_BC = X_BE * *c.X_EC;  // wrist camera moves with the gripper
          return c;
        }();
        const size_t frame = static_cast<size_t>(t) * size * size;
        auto& rgb = e.rgb[cam.name].data;
        auto& depth = e.depth[cam.name].data;
        auto& seg = e.segmentation[cam.name].data;
        rgb.resize(static_cast<size_t>(T) * size * size * 3);
        depth.resize(static_cast<size_t>(T) * size * size);
        seg.resize(static_cast<size_t>(T) * size * size);
        const Eigen::Matrix3d R = cam.X_BC.linear();
        const Vector3d o = cam.X_BC.translation();
        for (int v = 0; v < size; ++v) {
          for (int u = 0; u < size; ++u) {
            // Ray with unit z in the camera frame, so the ray parameter is the depth Z.
            const Vector3d d = R * Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
            double best = 1e30;
            Vector3d colour(0.55, 0.6, 0.7), normal(0, 0, 1);
            int id = 0;
            if (d.z() < -1e-9) {  // table top z = 0, wood outside the target area
              const double tt = -o.z() / d.z();
              const Vector3d hit = o + tt * d;
              best = tt;
              const bool in_area =
                  std::abs(hit.x() - area_center.x()) < 0.06 && std::abs(hit.y() - area_center.y()) < 0.06;
              colour = in_area ? Vector3d(0.15, 0.7, 0.2) : Vector3d(0.65, 0.5, 0.35);
              id = in_area ? 2 : 0;
            }
            for (const Box& b : boxes) {
              double tt;
              Vector3d n;
              if (hit_box(b, o, d, tt, n) && tt < best) {
                best = tt;
                colour = b.rgb;
                normal = n;
                id = b.id;
              }
            }
            const size_t i = frame + static_cast<size_t>(v) * size + u;
            const bool valid = best >= cam.depth_min_m && best <= cam.depth_max_m;
            depth[i] = valid ? static_cast<float>(best) : 0.0f;  // 0 = invalid, as the design says
            seg[i] = valid ? id : -1;
            const double shade = valid ? 0.45 + 0.55 * std::max(0.0, normal.dot(light)) : 0.0;
            for (int ch = 0; ch < 3; ++ch) {
              rgb[i * 3 + ch] = static_cast<std::uint8_t>(std::lround(255.0 * std::min(1.0, colour[ch] * shade)));
            }
          }
        }
      }
    }
    const bool success = (object.head<2>() - area_center.head<2>()).cwiseAbs().maxCoeff() < 0.06;
    cavla::set_delta_actions(e);
    e.success = success;
    e.rewards(T - 1) = success ? 1.0 : 0.0;
    e.dones.back() = 1;

    cavla::EpisodeFileInfo info;
    info.env_name = "SyntheticFreeGripperPickPlace";
    info.instruction = "put the red box on the green area";
    info.cot = "locate red box -> grasp red box -> lift -> move over green area -> lower -> release";
    info.task_id = "synthetic_pick_place";
    info.cameras = cameras;
    cavla::EpisodeWriter writer(argv[2], info);
    writer.write(e);
    writer.close();
    std::cout << "wrote " << argv[2] << ": " << T << " steps, " << cameras.size() << " cameras at " << size << "x"
              << size << ", success " << (success ? "true" : "false") << "\n";
  } catch (const cavla::Error& err) {
    std::cerr << "error: " << err.what() << "\n";
    return 1;
  }
  return 0;
}
