// cavla bridge echo --topic T [--domain D] [--count N] [--seconds S]       JSON lines of what arrives
// cavla bridge send-trajectory --in trajectory.csv [--domain D] [--topic T] [--robot YAML]
// cavla bench bridge --out F.json                                          latency, overhead, 1 kHz states
#include <atomic>
#include <cavla_bridge/bench.hpp>
#include <cavla_bridge/endpoints.hpp>
#include <cavla_common/errors.hpp>
#include <cavla_waypoints/robot_model.hpp>
#include <chrono>
#include <csignal>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli.hpp"
#include "progress.hpp"

namespace cavla::cli {
namespace {

std::atomic<bool> interrupted{false};

struct CommonDds {
  int domain = 0;
  std::string profiles = "configs/dds/profiles.xml", transport = "profile", secure, identity = "policy",
              profile = "cavla_participant";
  void add(CLI::App* app) {
    app->add_option("--secure", secure,
                    "DDS Security: a directory from scripts/make_dds_certs.sh (PKI-DH, signed access control, "
                    "AES-GCM)");
    app->add_option("--identity", identity, "Participant name of the certificate in --secure")->capture_default_str();
    app->add_option("--profile", profile, "Participant profile of the XML (cavla_secure_policy: DDS Security)")
        ->capture_default_str();
    app->add_option("--domain", domain, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 232));
    app->add_option("--profiles", profiles, "Fast DDS XML profiles")->capture_default_str();
    app->add_option("--transport", transport, "profile (SHM + UDP), shm or udp")
        ->capture_default_str()
        ->check(CLI::IsMember({"profile", "shm", "udp"}));
  }
  BridgeOptions options(const std::string& name) const {
    BridgeOptions b;
    b.domain_id = domain;
    b.profiles_path = profiles;
    b.transport = transport_from_string(transport);
    b.participant_name = name;
    b.participant_profile = profile;
    if (!secure.empty()) b.security = SecurityFiles::from_directory(secure, identity);
    return b;
  }
};

}  // namespace

void add_bridge_verbs(CLI::App& app) {
  CLI::App* bridge = app.add_subcommand("bridge", "The DDS link to controllers (ROS 2 wire types)");
  bridge->require_subcommand(1);

  struct EchoArgs {
    CommonDds dds;
    std::string topic;
    int count = 0;
    double seconds = 0.0, discovery_s = 10.0;
  };
  auto e = std::make_shared<EchoArgs>();
  CLI::App* echo = bridge->add_subcommand(
      "echo",
      "Print every message on a ROS topic as a JSON line {topic, type, message} (images as their\n"
      "size). The type comes from discovery, so a writer must exist. Stops after --count messages,\n"
      "after --seconds, or on Ctrl-C.");
  echo->add_option("--topic", e->topic, "ROS topic name, e.g. /joint_states")->required();
  e->dds.add(echo);
  echo->add_option("--count", e->count, "Stop after this many messages (0: no limit)")->capture_default_str();
  echo->add_option("--seconds", e->seconds, "Stop after this long (0: no limit)")->capture_default_str();
  echo->add_option("--discovery-timeout", e->discovery_s, "Seconds to wait for a writer")->capture_default_str();
  echo->callback([e] {
    Participant participant(e->dds.options("cavla_echo"));
    std::mutex m;
    int seen = 0;
    TopicEcho topic_echo(
        participant, e->topic,
        [&](const std::string& line) {
          const std::lock_guard<std::mutex> lock(m);
          if (e->count > 0 && seen >= e->count) return;
          std::cout << line << std::endl;
          ++seen;
        },
        e->discovery_s);
    std::cerr << "bridge echo: " << dds_topic(e->topic) << " (" << topic_echo.type_name() << ")\n";
    std::signal(SIGINT, [](int) { interrupted = true; });
    const auto start = std::chrono::steady_clock::now();
    while (!interrupted) {
      {
        const std::lock_guard<std::mutex> lock(m);
        if (e->count > 0 && seen >= e->count) break;
      }
      if (e->seconds > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > e->seconds)
        break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });

  struct SendArgs {
    CommonDds dds;
    std::string in, topic = Topics{}.joint_trajectory, robot = "configs/robots/panda.yaml";
    double wait_s = 10.0;
    int stride = 10;
  };
  auto s = std::make_shared<SendArgs>();
  CLI::App* send = bridge->add_subcommand(
      "send-trajectory",
      "Publish one trajectory (the CSV of `cavla waypoints smooth`) as a JointTrajectory with\n"
      "positions, velocities and accelerations of every --stride-th sample, once a subscriber has\n"
      "matched (within --wait seconds). Joint names come from the robot config. Prints JSON.");
  send->add_option("--in", s->in, "Trajectory CSV")->required()->check(CLI::ExistingFile);
  s->dds.add(send);
  send->add_option("--topic", s->topic, "ROS topic")->capture_default_str();
  send->add_option("--robot", s->robot, "Robot config (joint names)")->capture_default_str();
  send->add_option("--wait", s->wait_s, "Seconds to wait for a subscriber")->capture_default_str();
  send->add_option("--stride", s->stride, "Samples per trajectory point")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  send->callback([s] {
    const RobotModel robot = RobotModel::load(s->robot);
    const Trajectory t = read_trajectory_csv(s->in, robot.joint_names());
    Participant participant(s->dds.options("cavla_send_trajectory"));
    Topics topics;
    topics.joint_trajectory = s->topic;
    TrajectoryPublisher publisher(participant, topics);
    if (!publisher.wait_for_subscribers(1, s->wait_s)) {
      throw Error("no subscriber of " + dds_topic(s->topic) + " matched within " + std::to_string(s->wait_s) + " s");
    }
    publisher.publish(t, s->stride);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let reliable delivery finish
    std::cout << nlohmann::json{{"topic", dds_topic(s->topic)},
                                {"samples", t.samples.size()},
                                {"points", t.to_joint_trajectory_points(s->stride).size()},
                                {"duration_s", t.duration_s()},
                                {"subscribers", publisher.matched()}}
                     .dump(2)
              << "\n";
  });

  // The other process of `cavla bench bridge` (not for users).
  auto peer_args = std::make_shared<std::vector<std::string>>();
  CLI::App* peer = bridge->add_subcommand("bench-peer", "");  // an empty description hides it
  peer->allow_extras();
  peer->callback([peer] {
    const int rc = run_bench_peer(peer->remaining());
    if (rc != 0) throw Error("bench peer failed");
  });
}

void add_bridge_bench_verb(CLI::App& bench) {
  struct Args {
    CommonDds dds;
    std::string out = "bench_bridge.json";
    int messages = 2000;
    double states_seconds = 60.0;
  };
  auto a = std::make_shared<Args>();
  CLI::App* b =
      bench.add_subcommand("bridge",
                           "One-way latency of a JointTrajectory of 100 points x 7 joints from this process to a peer\n"
                           "process, through the bridge's typed API and through a raw Fast DDS writer of the same\n"
                           "payload, over shared memory and over UDP loopback (jointtrajectory_100x7_{shm,udp}_us,\n"
                           "raw_pingpong_same_payload_us, overhead_vs_raw_x), then joint states at 1 kHz, reliable\n"
                           "(joint_states_1khz_60s_count: sent, lost, p99 jitter).");
  b->add_option("--out", a->out, "Output JSON")->capture_default_str();
  b->add_option("--domain", a->dds.domain, "DDS domain id")->capture_default_str()->check(CLI::Range(0, 232));
  b->add_option("--profiles", a->dds.profiles, "Fast DDS XML profiles")->capture_default_str();
  b->add_option("--messages", a->messages, "Messages of each kind per transport")
      ->capture_default_str()
      ->check(CLI::Range(10, 1000000));
  b->add_option("--states-seconds", a->states_seconds, "Length of the 1 kHz joint-state stream")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 3600.0));
  b->callback([a] {
    nlohmann::json metrics;
    BridgeBenchOptions o;
    o.peer_command = {"/proc/self/exe", "bridge", "bench-peer"};
    o.messages = a->messages;
    o.states_seconds = a->states_seconds;
    double bridge_shm_p50 = 0.0, raw_shm_p50 = 0.0;
    for (const char* transport : {"shm", "udp"}) {
      o.bridge = a->dds.options("cavla_bench_bridge");
      o.bridge.transport = transport_from_string(transport);
      std::cerr << "bench bridge: " << transport << " latency (" << a->messages << " + " << a->messages
                << " messages) ..." << std::flush;
      const LatencyResult r = measure_trajectory_latency(o);
      std::cerr << " done\n";
      nlohmann::json m = stats(r.bridge_us);
      m["lost"] = r.lost;
      m["send_call_p50_us"] = stats(r.bridge_send_call_us)["p50"];
      m["raw_send_call_p50_us"] = stats(r.raw_send_call_us)["p50"];
      metrics[std::string("jointtrajectory_100x7_") + transport + "_us"] = m;
      nlohmann::json raw = stats(r.raw_us);
      metrics[std::string("raw_") + transport + "_same_payload_us"] = raw;
      if (std::string(transport) == "shm") {
        bridge_shm_p50 = m["p50"].get<double>();
        raw_shm_p50 = raw["p50"].get<double>();
        metrics["raw_pingpong_same_payload_us"] = raw;
        metrics["raw_pingpong_same_payload_us"]["transport"] = "shm";
      }
    }
    metrics["overhead_vs_raw_x"] = {{"value", bridge_shm_p50 / raw_shm_p50},
                                    {"of", "jointtrajectory_100x7_shm_us.p50 / raw_pingpong_same_payload_us.p50"}};
    o.bridge = a->dds.options("cavla_bench_bridge");
    o.bridge.transport = Transport::kSharedMemory;
    std::cerr << "bench bridge: joint states at 1 kHz for " << a->states_seconds << " s ..." << std::flush;
    const StateStreamResult st = measure_state_stream(o);
    std::cerr << " done\n";
    metrics["joint_states_1khz_60s_count"] = {{"value", st.sent},
                                              {"received", st.received},
                                              {"lost", st.lost},
                                              {"p50_jitter_us", st.jitter_p50_us},
                                              {"p99_jitter_us", st.jitter_p99_us},
                                              {"max_jitter_us", st.jitter_max_us},
                                              {"seconds", a->states_seconds},
                                              {"transport", "shm"}};
    const nlohmann::json out = {{"bench", "bridge"}, {"machine", machine_json()}, {"metrics", metrics}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
