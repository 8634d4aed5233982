#pragma once
/// @file bench.hpp
/// What `cavla bench bridge` measures, between this process and a peer process that it starts:
/// one-way latency of a JointTrajectory through the bridge's typed API against a raw Fast DDS
/// writer and reader of the same payload, over shared memory or UDP, and a 1 kHz joint-state
/// stream. Both processes read the same monotonic clock, so one-way times need no sync.
///
/// @code
///   cavla::BridgeBenchOptions o;                     // 100 points x 7 joints, SHM
///   o.peer_command = {"/proc/self/exe", "bridge", "bench-peer"};
///   const cavla::LatencyResult r = cavla::measure_trajectory_latency(o);
/// @endcode

#include <string>
#include <vector>

#include "cavla_bridge/participant.hpp"

namespace cavla {

struct BridgeBenchOptions {
  BridgeOptions bridge;                   ///< domain, profiles and transport of both processes
  std::vector<std::string> peer_command;  ///< argv of the peer; the bench appends its options
  int messages = 2000;                    ///< of each kind (bridge and raw, interleaved)
  int points = 100;                       ///< trajectory points
  int joints = 7;
  double states_seconds = 60.0;  ///< joint states at 1 kHz for this long
  double timeout_s = 10.0;       ///< per message and for matching
};

struct LatencyResult {
  std::vector<double> bridge_us;  ///< one-way, through TrajectoryPublisher and the typed reader path
  std::vector<double> raw_us;     ///< one-way, raw DataWriter::write of a prepared message
  int lost = 0;                   ///< messages that did not come back within the timeout
  std::vector<double> bridge_send_call_us, raw_send_call_us;  ///< time inside publish() / write()
};

struct StateStreamResult {
  int sent = 0, received = 0, lost = 0;
  /// |arrival interval - 1 ms| of consecutive messages at the peer, us.
  double jitter_p50_us = 0.0, jitter_p99_us = 0.0, jitter_max_us = 0.0;
};

/// Starts the peer, measures, stops it. Throws BridgeError when the peer does not start or match.
LatencyResult measure_trajectory_latency(const BridgeBenchOptions& options);
/// Publishes joint states at 1 kHz (reliable) to the peer for `states_seconds`.
StateStreamResult measure_state_stream(const BridgeBenchOptions& options);

/// The peer's side (the hidden verb `cavla bridge bench-peer`): answers every trajectory with
/// its arrival time and counts joint states, until its standard input closes. `argv` holds
/// "--domain D --transport T --profiles P".
int run_bench_peer(const std::vector<std::string>& args);

}  // namespace cavla
