#include "cavla_bridge/bench.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include <sensor_msgs/msg/JointStatePubSubTypes.h>
#include <trajectory_msgs/msg/JointTrajectoryPubSubTypes.h>

#include "cavla_bridge/endpoints.hpp"
#include "convert.hpp"
#include "dds.hpp"
#include "subprocess.hpp"

namespace cavla {
namespace {

// The bench's own topics, so that it never disturbs a running controller.
constexpr const char* kBridgeTopic = "cavla_bench/bridge";
constexpr const char* kRawTopic = "cavla_bench/raw";
constexpr const char* kBackTopic = "cavla_bench/back";
constexpr const char* kStatesTopic = "cavla_bench/joint_states";

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::vector<std::string> peer_argv(const BridgeBenchOptions& o) {
  std::vector<std::string> argv = o.peer_command;
  for (const std::string& a :
       {std::string("--domain"), std::to_string(o.bridge.domain_id), std::string("--transport"),
        std::string(to_string(o.bridge.transport)), std::string("--profiles"), o.bridge.profiles_path}) {
    argv.push_back(a);
  }
  return argv;
}

Trajectory bench_trajectory(int points, int joints) {
  Trajectory t;
  for (int j = 0; j < joints; ++j) t.joint_names.push_back("joint" + std::to_string(j + 1));
  for (int k = 0; k < points; ++k) {
    TrajectorySample s;
    s.t_s = 0.01 * k;
    s.q = Eigen::VectorXd::LinSpaced(joints, -1.0, 1.0) + Eigen::VectorXd::Constant(joints, 1e-3 * k);
    s.dq = Eigen::VectorXd::Constant(joints, 0.1);
    s.ddq = Eigen::VectorXd::Zero(joints);
    t.samples.push_back(s);
  }
  return t;
}

void start_peer(Subprocess& peer) {
  const std::string ready = peer.line();
  if (ready != "ready") throw BridgeError("bench peer did not start (it said '" + ready + "')");
}

}  // namespace

LatencyResult measure_trajectory_latency(const BridgeBenchOptions& o) {
  Subprocess peer(peer_argv(o));
  start_peer(peer);
  Participant participant(o.bridge);
  auto& p = participant.impl();
  Topics topics;
  topics.joint_trajectory = kBridgeTopic;
  TrajectoryPublisher bridge(participant, topics);
  dds::DataWriter* raw = p.writer(p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(kRawTopic), kCommandWriter);

  std::mutex m;
  std::condition_variable cv;
  std::int64_t back_sent_ns = -1, back_arrived_ns = 0;
  TakeAll<trajectory_msgs::msg::JointTrajectory> back_listener([&](const trajectory_msgs::msg::JointTrajectory& msg,
                                                                   const dds::SampleInfo&) {
    const std::lock_guard<std::mutex> lock(m);
    back_sent_ns = static_cast<std::int64_t>(msg.header().stamp().sec()) * 1000000000 + msg.header().stamp().nanosec();
    back_arrived_ns = std::stoll(msg.header().frame_id());
    cv.notify_all();
  });
  dds::DataReader* back =
      p.reader(p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(kBackTopic), kCommandReader, &back_listener);

  const auto matched = [&] {
    return bridge.matched() >= 1 && matched_subscriptions(raw) >= 1 && matched_publications(back) >= 1;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.timeout_s);
  while (!matched()) {
    if (std::chrono::steady_clock::now() > deadline) throw BridgeError("bench peer did not match within the timeout");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let discovery settle

  const Trajectory trajectory = bench_trajectory(o.points, o.joints);
  trajectory_msgs::msg::JointTrajectory prepared = convert::to_msg(trajectory, 1, 0.0);
  LatencyResult r;
  auto one = [&](bool through_bridge) {
    std::unique_lock<std::mutex> lock(m);
    back_sent_ns = -1;
    lock.unlock();
    const std::int64_t sent = now_ns();
    if (through_bridge) {
      bridge.publish(trajectory, 1, 1e-9 * static_cast<double>(sent));
    } else {
      prepared.header().stamp().sec(static_cast<std::int32_t>(sent / 1000000000));
      prepared.header().stamp().nanosec(static_cast<std::uint32_t>(sent % 1000000000));
      raw->write(&prepared);
    }
    (through_bridge ? r.bridge_send_call_us : r.raw_send_call_us)
        .push_back(1e-3 * static_cast<double>(now_ns() - sent));
    lock.lock();
    // The stamp survives the double conversion to within a few ns: match on 1 us.
    const bool ok = cv.wait_for(lock, std::chrono::duration<double>(o.timeout_s),
                                [&] { return back_sent_ns >= 0 && std::abs(back_sent_ns - sent) < 1000; });
    if (!ok) {
      ++r.lost;
      return;
    }
    (through_bridge ? r.bridge_us : r.raw_us).push_back(1e-3 * static_cast<double>(back_arrived_ns - sent));
  };
  for (int i = 0; i < 50; ++i) {  // warm-up
    one(true);
    one(false);
  }
  r = LatencyResult{};
  for (int i = 0; i < o.messages; ++i) {  // interleaved, so that load hits both alike
    one(i % 2 == 0);
    one(i % 2 != 0);
  }
  p.remove(back);
  p.remove(raw);
  peer.close_stdin();
  peer.wait();
  return r;
}

StateStreamResult measure_state_stream(const BridgeBenchOptions& o) {
  Subprocess peer(peer_argv(o));
  start_peer(peer);
  Participant participant(o.bridge);
  Topics topics;
  topics.joint_states = kStatesTopic;
  std::vector<std::string> names;
  for (int j = 0; j < o.joints; ++j) names.push_back("joint" + std::to_string(j + 1));
  StatePublisher states(participant, names, topics);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.timeout_s);
  while (states.matched() < 1) {
    if (std::chrono::steady_clock::now() > deadline) throw BridgeError("bench peer did not match within the timeout");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  StateStreamResult r;
  RobotState s;
  s.q = Eigen::VectorXd::Zero(o.joints);
  s.dq = Eigen::VectorXd::Zero(o.joints);
  const int n = static_cast<int>(o.states_seconds * 1000.0);
  auto next = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) {
    s.stamp_s = 1e-3 * i;  // the index, for the peer's loss count
    s.q(0) = 1e-3 * i;
    states.publish(s);
    ++r.sent;
    next += std::chrono::microseconds(1000);
    std::this_thread::sleep_until(next);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last ones in flight
  peer.close_stdin();
  const nlohmann::json j = nlohmann::json::parse(peer.line());
  peer.wait();
  r.received = j.at("received").get<int>();
  r.lost = r.sent - j.at("distinct").get<int>();
  r.jitter_p50_us = j.at("jitter_p50_us").get<double>();
  r.jitter_p99_us = j.at("jitter_p99_us").get<double>();
  r.jitter_max_us = j.at("jitter_max_us").get<double>();
  return r;
}

int run_bench_peer(const std::vector<std::string>& args) {
  BridgeOptions b;
  b.participant_name = "cavla_bench_peer";
  for (std::size_t i = 0; i + 1 < args.size(); i += 2) {
    if (args[i] == "--domain")
      b.domain_id = std::stoi(args[i + 1]);
    else if (args[i] == "--transport")
      b.transport = transport_from_string(args[i + 1]);
    else if (args[i] == "--profiles")
      b.profiles_path = args[i + 1];
    else
      throw BridgeError("bench peer: unknown option " + args[i]);
  }
  Participant participant(b);
  auto& p = participant.impl();
  dds::DataWriter* back =
      p.writer(p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(kBackTopic), kCommandWriter);
  std::mutex m;
  auto answer = [&](trajectory_msgs::msg::JointTrajectory& msg, bool through_bridge) {
    trajectory_msgs::msg::JointTrajectory reply;
    reply.header().stamp(msg.header().stamp());
    if (through_bridge) {
      // What a controller does with it: the typed points (ControllerEndpoint's first step).
      const std::vector<JointTrajectoryPoint> points = convert::points_from_msg(std::move(msg));
      if (points.empty()) return;
    }
    const std::int64_t arrived = now_ns();
    reply.header().frame_id(std::to_string(arrived));
    const std::lock_guard<std::mutex> lock(m);
    back->write(&reply);
  };
  TakeAll<trajectory_msgs::msg::JointTrajectory> bridge_listener(
      [&](trajectory_msgs::msg::JointTrajectory& msg, const dds::SampleInfo&) { answer(msg, true); });
  TakeAll<trajectory_msgs::msg::JointTrajectory> raw_listener(
      [&](trajectory_msgs::msg::JointTrajectory& msg, const dds::SampleInfo&) { answer(msg, false); });
  std::vector<double> jitter_us;
  std::set<std::int64_t> indices;
  int received = 0;
  std::int64_t last = -1;
  TakeAll<sensor_msgs::msg::JointState> state_listener(
      [&](const sensor_msgs::msg::JointState& msg, const dds::SampleInfo&) {
        const std::int64_t t = now_ns();
        const std::lock_guard<std::mutex> lock(m);
        ++received;
        indices.insert(std::llround(convert::from_time(msg.header().stamp()) * 1000.0));
        if (last >= 0) jitter_us.push_back(std::abs(1e-3 * static_cast<double>(t - last) - 1000.0));
        last = t;
      });
  dds::DataReader* r1 = p.reader(p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(kBridgeTopic), kCommandReader,
                                 &bridge_listener);
  dds::DataReader* r2 =
      p.reader(p.topic<trajectory_msgs::msg::JointTrajectoryPubSubType>(kRawTopic), kCommandReader, &raw_listener);
  dds::DataReader* r3 =
      p.reader(p.topic<sensor_msgs::msg::JointStatePubSubType>(kStatesTopic), kStateReader, &state_listener);
  std::cout << "ready" << std::endl;
  for (std::string line; std::getline(std::cin, line);) {
  }
  p.remove(r1);
  p.remove(r2);
  p.remove(r3);
  const std::lock_guard<std::mutex> lock(m);
  std::sort(jitter_us.begin(), jitter_us.end());
  auto pct = [&](double q) {
    return jitter_us.empty() ? 0.0 : jitter_us[static_cast<std::size_t>(q * static_cast<double>(jitter_us.size() - 1))];
  };
  std::cout << nlohmann::json{{"received", received},
                              {"distinct", indices.size()},
                              {"jitter_p50_us", pct(0.5)},
                              {"jitter_p99_us", pct(0.99)},
                              {"jitter_max_us", pct(1.0)}}
                   .dump()
            << std::endl;
  p.remove(back);
  return 0;
}

}  // namespace cavla
