#include "convert.hpp"

#include <cmath>
#include <cstring>
#include <limits>

namespace cavla::convert {
namespace {

nlohmann::json to_json(const std_msgs::msg::Header& h) {
  return {{"stamp", {{"sec", h.stamp().sec()}, {"nanosec", h.stamp().nanosec()}}}, {"frame_id", h.frame_id()}};
}

std_msgs::msg::Header header(double stamp_s, const std::string& frame_id) {
  std_msgs::msg::Header h;
  h.stamp(to_time(stamp_s));
  h.frame_id(frame_id);
  return h;
}

std::vector<double> to_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

bool host_is_big_endian() {
  const std::uint16_t one = 1;
  std::uint8_t first = 0;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

template <typename T>
T read_value(const std::uint8_t* p, bool swap) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

}  // namespace

builtin_interfaces::msg::Time to_time(double t_s) {
  if (!std::isfinite(t_s) || t_s < 0.0)
    throw BridgeError("time stamp must be finite and >= 0, got " + std::to_string(t_s));
  builtin_interfaces::msg::Time t;
  double sec = std::floor(t_s);
  auto ns = static_cast<std::uint32_t>(std::llround((t_s - sec) * 1e9));
  if (ns >= 1000000000u) {
    ns -= 1000000000u;
    sec += 1.0;
  }
  t.sec(static_cast<std::int32_t>(sec));
  t.nanosec(ns);
  return t;
}
double from_time(const builtin_interfaces::msg::Time& t) { return t.sec() + 1e-9 * t.nanosec(); }

builtin_interfaces::msg::Duration to_duration(double t_s) {
  const auto t = to_time(t_s);
  builtin_interfaces::msg::Duration d;
  d.sec(t.sec());
  d.nanosec(t.nanosec());
  return d;
}
double from_duration(const builtin_interfaces::msg::Duration& d) { return d.sec() + 1e-9 * d.nanosec(); }

trajectory_msgs::msg::JointTrajectory to_msg(const Trajectory& trajectory, int stride, double stamp_s) {
  trajectory_msgs::msg::JointTrajectory msg;
  fill_msg(trajectory, stride, stamp_s, msg);
  return msg;
}

void fill_msg(const Trajectory& trajectory, int stride, double stamp_s, trajectory_msgs::msg::JointTrajectory& msg) {
  if (stride < 1) throw BridgeError("trajectory stride must be >= 1, got " + std::to_string(stride));
  msg.header().stamp(to_time(stamp_s));
  msg.header().frame_id().clear();
  if (msg.joint_names() != trajectory.joint_names) msg.joint_names(trajectory.joint_names);
  // One pass: each published sample is checked (times, sizes, finite joint values; not the
  // Cartesian poses Trajectory::validate also checks) as it is copied. This runs on every publish.
  const std::vector<std::size_t> indices = trajectory.point_indices(stride);
  const auto n = static_cast<Eigen::Index>(trajectory.joint_names.size());
  msg.points().resize(indices.size());
  double previous = -1.0;
  for (std::size_t k = 0; k < indices.size(); ++k) {
    const TrajectorySample& s = trajectory.samples[indices[k]];
    const bool sizes = s.q.size() == n && s.dq.size() == n && s.ddq.size() == n;
    if (!sizes || !std::isfinite(s.t_s) || s.t_s <= previous || !s.q.allFinite() || !s.dq.allFinite() ||
        !s.ddq.allFinite()) {
      msg.points().clear();
      throw BridgeError(
          "cannot publish the trajectory: sample " + std::to_string(indices[k]) +
          (sizes ? " has a non-finite value or a time that does not increase"
                 : " has " + std::to_string(s.q.size()) + " positions for " + std::to_string(n) + " joint names"));
    }
    previous = s.t_s;
    auto& p = msg.points()[k];
    p.positions().assign(s.q.data(), s.q.data() + n);
    p.velocities().assign(s.dq.data(), s.dq.data() + n);
    p.accelerations().assign(s.ddq.data(), s.ddq.data() + n);
    p.effort().clear();
    p.time_from_start(to_duration(s.t_s));
  }
}

std::vector<JointTrajectoryPoint> points_from_msg(trajectory_msgs::msg::JointTrajectory&& msg) {
  std::vector<JointTrajectoryPoint> out;
  out.reserve(msg.points().size());
  for (auto& p : msg.points()) {  // the message is spent: its vectors move
    out.push_back({std::move(p.positions()), std::move(p.velocities()), std::move(p.accelerations()),
                   from_duration(p.time_from_start())});
  }
  return out;
}

trajectory_msgs::msg::MultiDOFJointTrajectory to_cartesian_msg(const Trajectory& trajectory, int stride,
                                                               const std::string& frame) {
  if (stride < 1) throw BridgeError("trajectory stride must be >= 1, got " + std::to_string(stride));
  if (trajectory.samples.empty()) throw BridgeError("cannot publish an empty Cartesian trajectory");
  trajectory_msgs::msg::MultiDOFJointTrajectory msg;
  msg.header(header(0.0, "base"));
  msg.joint_names({frame});
  const std::size_t n = trajectory.samples.size();
  for (std::size_t i = 0; i < n; i += static_cast<std::size_t>(stride)) {
    const std::size_t k = (i + static_cast<std::size_t>(stride) >= n) ? n - 1 : i;  // always end on the last
    const TrajectorySample& s = trajectory.samples[k];
    trajectory_msgs::msg::MultiDOFJointTrajectoryPoint p;
    geometry_msgs::msg::Transform X;
    const Eigen::Quaterniond q(s.X_BE.linear());
    X.translation().x(s.X_BE.translation().x());
    X.translation().y(s.X_BE.translation().y());
    X.translation().z(s.X_BE.translation().z());
    X.rotation().w(q.w());
    X.rotation().x(q.x());
    X.rotation().y(q.y());
    X.rotation().z(q.z());
    geometry_msgs::msg::Twist V;
    V.angular().x(s.V_BE(0));
    V.angular().y(s.V_BE(1));
    V.angular().z(s.V_BE(2));
    V.linear().x(s.V_BE(3));
    V.linear().y(s.V_BE(4));
    V.linear().z(s.V_BE(5));
    p.transforms({X});
    p.velocities({V});
    p.time_from_start(to_duration(s.t_s));
    msg.points().push_back(std::move(p));
    if (k == n - 1) break;
  }
  return msg;
}

std::vector<TrajectorySample> samples_from_msg(const trajectory_msgs::msg::MultiDOFJointTrajectory& msg) {
  std::vector<TrajectorySample> out;
  for (std::size_t i = 0; i < msg.points().size(); ++i) {
    const auto& p = msg.points()[i];
    if (p.transforms().size() != 1) {
      throw BridgeError("Cartesian trajectory point " + std::to_string(i) + " has " +
                        std::to_string(p.transforms().size()) + " transforms, expected 1");
    }
    TrajectorySample s;
    s.t_s = from_duration(p.time_from_start());
    const auto& X = p.transforms()[0];
    s.X_BE.translation() = Eigen::Vector3d(X.translation().x(), X.translation().y(), X.translation().z());
    s.X_BE.linear() = Eigen::Quaterniond(X.rotation().w(), X.rotation().x(), X.rotation().y(), X.rotation().z())
                          .normalized()
                          .toRotationMatrix();
    if (!p.velocities().empty()) {
      const auto& V = p.velocities()[0];
      s.V_BE << V.angular().x(), V.angular().y(), V.angular().z(), V.linear().x(), V.linear().y(), V.linear().z();
    }
    out.push_back(s);
  }
  return out;
}

sensor_msgs::msg::JointState to_msg(const RobotState& state, const std::vector<std::string>& joint_names) {
  if (static_cast<std::size_t>(state.q.size()) != joint_names.size() ||
      (state.dq.size() != 0 && state.dq.size() != state.q.size())) {
    throw BridgeError("joint state: " + std::to_string(state.q.size()) + " positions and " +
                      std::to_string(state.dq.size()) + " velocities for " + std::to_string(joint_names.size()) +
                      " joint names");
  }
  sensor_msgs::msg::JointState msg;
  msg.header(header(state.stamp_s, ""));
  msg.name(joint_names);
  msg.position(to_vector(state.q));
  msg.velocity(to_vector(state.dq));
  return msg;
}

RobotState from_msg(const sensor_msgs::msg::JointState& msg) {
  const std::size_t n = msg.name().size();
  if (msg.position().size() != n || (!msg.velocity().empty() && msg.velocity().size() != n)) {
    throw BridgeError("joint state: " + std::to_string(msg.position().size()) + " positions and " +
                      std::to_string(msg.velocity().size()) + " velocities for " + std::to_string(n) + " names");
  }
  RobotState s;
  s.stamp_s = from_time(msg.header().stamp());
  s.q = Eigen::Map<const Eigen::VectorXd>(msg.position().data(), static_cast<Eigen::Index>(n));
  s.dq = msg.velocity().empty()
             ? Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n))
             : Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(msg.velocity().data(), static_cast<Eigen::Index>(n)));
  return s;
}

sensor_msgs::msg::Image color_msg(const RgbdFrame& frame) {
  const auto& im = frame.rgb;
  if (im.channels != 3 || im.data.size() != static_cast<std::size_t>(im.width) * im.height * 3) {
    throw BridgeError("colour image of camera '" + frame.camera + "' is not H x W x 3");
  }
  sensor_msgs::msg::Image msg;
  msg.header(header(frame.stamp_s, frame.camera));
  msg.height(static_cast<std::uint32_t>(im.height));
  msg.width(static_cast<std::uint32_t>(im.width));
  msg.encoding("rgb8");
  msg.is_bigendian(0);
  msg.step(static_cast<std::uint32_t>(3 * im.width));
  msg.data(im.data);
  return msg;
}

sensor_msgs::msg::Image depth_msg(const RgbdFrame& frame, DepthEncoding encoding) {
  const auto& d = frame.depth;
  if (d.channels != 1 || d.data.size() != static_cast<std::size_t>(d.width) * d.height) {
    throw BridgeError("depth image of camera '" + frame.camera + "' is not H x W");
  }
  sensor_msgs::msg::Image msg;
  msg.header(header(frame.stamp_s, frame.camera));
  msg.height(static_cast<std::uint32_t>(d.height));
  msg.width(static_cast<std::uint32_t>(d.width));
  msg.is_bigendian(host_is_big_endian() ? 1 : 0);
  if (encoding == DepthEncoding::k32FC1) {
    msg.encoding("32FC1");
    msg.step(static_cast<std::uint32_t>(4 * d.width));
    msg.data().resize(4 * d.data.size());
    std::memcpy(msg.data().data(), d.data.data(), msg.data().size());
  } else {
    msg.encoding("16UC1");
    msg.step(static_cast<std::uint32_t>(2 * d.width));
    std::vector<std::uint16_t> mm(d.data.size());
    for (std::size_t i = 0; i < mm.size(); ++i) {
      const float m = d.data[i];
      // Invalid (NaN, <= 0) and out-of-range readings become 0, ROS's "no return".
      mm[i] = (std::isfinite(m) && m > 0.0f && m * 1000.0f < 65535.5f)
                  ? static_cast<std::uint16_t>(std::lround(m * 1000.0f))
                  : std::uint16_t{0};
    }
    msg.data().resize(2 * mm.size());
    std::memcpy(msg.data().data(), mm.data(), msg.data().size());
  }
  return msg;
}

Image<std::uint8_t> rgb_from_msg(const sensor_msgs::msg::Image& msg) {
  const std::string& enc = msg.encoding();
  if (enc != "rgb8" && enc != "bgr8") throw BridgeError("colour image encoding '" + enc + "' is not rgb8 or bgr8");
  const int W = static_cast<int>(msg.width()), H = static_cast<int>(msg.height());
  if (msg.step() < 3u * msg.width() || msg.data().size() < static_cast<std::size_t>(msg.step()) * msg.height()) {
    throw BridgeError("colour image: " + std::to_string(msg.data().size()) + " bytes for " + std::to_string(W) + "x" +
                      std::to_string(H) + " with step " + std::to_string(msg.step()));
  }
  Image<std::uint8_t> out(W, H, 3);
  for (int v = 0; v < H; ++v) {
    const std::uint8_t* row = msg.data().data() + static_cast<std::size_t>(v) * msg.step();
    for (int u = 0; u < W; ++u) {
      for (int c = 0; c < 3; ++c) out.at(v, u, c) = row[3 * u + (enc == "bgr8" ? 2 - c : c)];
    }
  }
  return out;
}

Image<float> depth_from_msg(const sensor_msgs::msg::Image& msg) {
  const std::string& enc = msg.encoding();
  std::size_t bytes = 0;
  if (enc == "32FC1")
    bytes = 4;
  else if (enc == "16UC1" || enc == "mono16")
    bytes = 2;
  else
    throw BridgeError("depth image encoding '" + enc + "' is not 32FC1 or 16UC1");
  const int W = static_cast<int>(msg.width()), H = static_cast<int>(msg.height());
  if (msg.step() < bytes * msg.width() || msg.data().size() < static_cast<std::size_t>(msg.step()) * msg.height()) {
    throw BridgeError("depth image: " + std::to_string(msg.data().size()) + " bytes for " + std::to_string(W) + "x" +
                      std::to_string(H) + " " + enc + " with step " + std::to_string(msg.step()));
  }
  const bool swap = (msg.is_bigendian() != 0) != host_is_big_endian();
  Image<float> out(W, H, 1);
  for (int v = 0; v < H; ++v) {
    const std::uint8_t* row = msg.data().data() + static_cast<std::size_t>(v) * msg.step();
    for (int u = 0; u < W; ++u) {
      out.at(v, u) = bytes == 4 ? read_value<float>(row + 4 * u, swap)
                                : 0.001f * static_cast<float>(read_value<std::uint16_t>(row + 2 * u, swap));
    }
  }
  return out;
}

sensor_msgs::msg::CameraInfo to_msg(const CameraModel& camera, double stamp_s) {
  sensor_msgs::msg::CameraInfo msg;
  msg.header(header(stamp_s, camera.name));
  msg.height(static_cast<std::uint32_t>(camera.height));
  msg.width(static_cast<std::uint32_t>(camera.width));
  msg.distortion_model("plumb_bob");
  msg.d({0.0, 0.0, 0.0, 0.0, 0.0});  // rendered and rectified: no distortion
  msg.k({camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0});
  msg.r({1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0});
  msg.p({camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0});
  return msg;
}

CameraModel from_msg(const sensor_msgs::msg::CameraInfo& msg, const std::string& name) {
  CameraModel c;
  c.name = name;
  c.width = static_cast<int>(msg.width());
  c.height = static_cast<int>(msg.height());
  c.fx = msg.k()[0];
  c.cx = msg.k()[2];
  c.fy = msg.k()[4];
  c.cy = msg.k()[5];
  try {
    c.validate();
  } catch (const InvalidArgument& e) {
    throw BridgeError(std::string("camera info of '") + name + "': " + e.what());
  }
  return c;
}

nlohmann::json to_json(const trajectory_msgs::msg::JointTrajectory& m) {
  nlohmann::json points = nlohmann::json::array();
  for (const auto& p : m.points()) {
    points.push_back({{"positions", p.positions()},
                      {"velocities", p.velocities()},
                      {"accelerations", p.accelerations()},
                      {"effort", p.effort()},
                      {"time_from_start", from_duration(p.time_from_start())}});
  }
  return {{"header", to_json(m.header())}, {"joint_names", m.joint_names()}, {"points", points}};
}

nlohmann::json to_json(const trajectory_msgs::msg::MultiDOFJointTrajectory& m) {
  nlohmann::json points = nlohmann::json::array();
  for (const auto& p : m.points()) {
    nlohmann::json transforms = nlohmann::json::array();
    for (const auto& X : p.transforms()) {
      transforms.push_back({{"translation", {X.translation().x(), X.translation().y(), X.translation().z()}},
                            {"rotation", {X.rotation().x(), X.rotation().y(), X.rotation().z(), X.rotation().w()}}});
    }
    points.push_back({{"transforms", transforms},
                      {"velocities", p.velocities().size()},
                      {"time_from_start", from_duration(p.time_from_start())}});
  }
  return {{"header", to_json(m.header())}, {"joint_names", m.joint_names()}, {"points", points}};
}

nlohmann::json to_json(const sensor_msgs::msg::JointState& m) {
  return {{"header", to_json(m.header())},
          {"name", m.name()},
          {"position", m.position()},
          {"velocity", m.velocity()},
          {"effort", m.effort()}};
}

nlohmann::json to_json(const sensor_msgs::msg::Image& m) {
  return {{"header", to_json(m.header())},
          {"height", m.height()},
          {"width", m.width()},
          {"encoding", m.encoding()},
          {"is_bigendian", m.is_bigendian()},
          {"step", m.step()},
          {"data_bytes", m.data().size()}};
}

nlohmann::json to_json(const sensor_msgs::msg::CameraInfo& m) {
  return {{"header", to_json(m.header())},
          {"height", m.height()},
          {"width", m.width()},
          {"distortion_model", m.distortion_model()},
          {"d", m.d()},
          {"k", m.k()},
          {"r", m.r()},
          {"p", m.p()}};
}

nlohmann::json to_json(const control_msgs::msg::GripperCommand& m) {
  return {{"position", m.position()}, {"max_effort", m.max_effort()}};
}

}  // namespace cavla::convert
