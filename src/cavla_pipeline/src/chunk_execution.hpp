#pragma once
// Private to `cavla`: how the loop executes the policy's chunks, shared by `cavla run` (over DDS)
// and the bench's lockstep loop (`sim eval --transport inproc`), so that both decide alike when a
// step plans and what keeps running when it does not, and when the policy has stopped getting
// anywhere (StallWatch).

#include <cavla_common/types.hpp>
#include <deque>
#include <optional>
#include <string>

namespace cavla::cli {

/// How the loop executes the policy's chunks.
enum class Execution {
  kClosedLoop,  ///< replan every step; each chunk replaces the running one (the default)
  kEnsembled,   ///< replan every step, each chunk blended with the earlier ones (ChunkEnsemble)
  kOpenLoop,    ///< run each chunk to its end, the next planned one period before (the paper's)
};
/// What the deployed loop and `sim eval` run unless told otherwise: replanning every step with
/// each chunk blended with the earlier ones. On split0's seen tasks (dev seed 2000, 4 trials per
/// task, docs/ARCHITECTURE.md "Temporal ensembling") it succeeded 14 of 28 times where each chunk
/// replacing the last did 5 and each chunk run to its end 4.
constexpr Execution kDefaultExecution = Execution::kEnsembled;
/// "closed_loop", "ensembled" or "open_loop".
const char* to_string(Execution e);
/// What a policy's name says of it: "" for closed loop (the default), else " (open loop)" or " (ensembled)".
std::string execution_suffix(Execution e);
/// The inverse of to_string; anything else throws InvalidArgument naming `what` and the value.
Execution parse_execution(const std::string& text, const std::string& what = "execution");

/// The trajectory the controller runs, as the step that sent it left it. It answers two
/// questions of every step: does it run the policy (ChunkExecution::plans), and what goes out
/// again when it sends nothing new (ChunkExecution::running). A controller's watchdog stops the
/// arm when no trajectory arrives for its deadline (0.1 s by default, two steps at 20 Hz), so a
/// step that keeps the running trajectory sends it again with its stamp; the controller skips
/// what has run, and the motion is unchanged.
///
/// Times are on the robot state's clock (s): a trajectory starts at the stamp of the state it
/// was planned from.
class ChunkExecution {
 public:
  /// `period_s`: the loop's period (s, > 0); throws InvalidArgument otherwise.
  ChunkExecution(Execution mode, double period_s);

  /// Whether the step at `stamp_s` runs the policy: always in closed loop (ensembled or not) or with nothing
  /// running; in open loop once the running chunk ends within the next period, so that the
  /// next chunk starts from its state (continuous, warm-started) rather than from a standstill.
  bool plans(double stamp_s) const;
  /// A trajectory went out, starting at `stamp_s`: it replaces the running one.
  void sent(Trajectory trajectory, double stamp_s);
  /// The arm holds: nothing runs.
  void held();
  /// The running trajectory while it lasts beyond `stamp_s`; nullptr when nothing runs then.
  const Trajectory* running(double stamp_s) const;
  /// The stamp the running trajectory starts at (s).
  double running_stamp_s() const { return stamp_s_; }
  Execution mode() const { return mode_; }

 private:
  Execution mode_;
  double period_s_;
  std::optional<Trajectory> running_;
  double stamp_s_ = 0.0;
};

/// Temporal ensembling of overlapping chunks, as ACT (Zhao et al., 2023) does in closed loop:
/// each waypoint of a new chunk becomes the weighted mean of what the recent chunks predicted for
/// the same instant (positions and gripper values averaged, rotations by their normalized
/// quaternion mean), the new chunk weighted 1 and one planned `age_s` earlier exp(-decay * age_s).
/// Replanning every step then reacts to each new observation without the jitter of following
/// each chunk alone. Earlier chunks are interpolated at the new chunk's instants, so the stamps
/// need not be one period apart (over DDS they are not).
class ChunkEnsemble {
 public:
  /// `decay_per_s` (1/s, >= 0): 0 weighs every chunk that covers an instant alike. Throws
  /// InvalidArgument otherwise.
  explicit ChunkEnsemble(double decay_per_s = 0.0);
  /// Adds `chunk`, planned from the state at `stamp_s` (s), and returns it blended with the
  /// earlier chunks that cover its instants. A stamp earlier than the last one starts afresh.
  ActionChunk blend(const ActionChunk& chunk, double stamp_s);
  /// Forgets every chunk: after a hold, a reach or a new motion, what they predicted no longer
  /// applies.
  void clear() { history_.clear(); }
  /// How many earlier chunks the last blend used for some instant.
  std::size_t blended() const { return blended_; }

 private:
  struct Planned {
    double stamp_s;
    ActionChunk chunk;
  };
  double decay_per_s_;
  std::deque<Planned> history_;
  std::size_t blended_ = 0;
};

/// Watches for the policy's fixed points: the hand open and standing still although the loop
/// sends trajectories. In the bench's failed trials that never touch their object the arm
/// stands a few centimetres above and beside it from about step 150 to the end, and nothing
/// holds it; a retry from the rest posture came back to the same spot (docs/ARCHITECTURE.md,
/// "a stall watch that retries from rest"). So this only tells: the operator, not the loop,
/// decides what to do about it.
///
/// Only the steps at which the policy ran count: a hold or a reach under way is the loop's
/// doing, and its log already says why. Times are on the robot state's clock (s).
class StallWatch {
 public:
  /// When a stillness counts as a stall.
  struct Limits {
    double radius_m = 0.01;  ///< m, how far the TCP may wander from where the stillness began
    double after_s = 2.0;    ///< s, how long it must last (forty steps at 20 Hz)
  };
  /// Throws InvalidArgument unless both limits are finite and > 0.
  explicit StallWatch(Limits limits);
  StallWatch() : StallWatch(Limits{}) {}

  /// One step at which the policy ran: the TCP at `p_BE` (m), the hand open or not. Returns
  /// how long (s) the open hand has now stood within `radius_m` of `anchor_B()`; 0 when it has
  /// just moved away, or closed (a grasp, which the stall is not).
  double update(const Eigen::Vector3d& p_BE, bool hand_open, double stamp_s);
  /// Whether the last update made the stillness a stall, once per stall: true at the step it
  /// first lasts `after_s`, false at the steps after it.
  bool began() const { return began_; }
  /// How long (s) the open hand has stood still, as the last update returned.
  double still_s() const { return still_s_; }
  const Limits& limits() const { return limits_; }
  /// Where the stillness began (m, in base); meaningful while still_s() > 0.
  const Eigen::Vector3d& anchor_B() const { return anchor_B_; }
  /// A new task or motion: nothing watched yet.
  void reset();

 private:
  Limits limits_;
  std::optional<double> since_s_;  // when the open hand came to `anchor_B_`
  Eigen::Vector3d anchor_B_ = Eigen::Vector3d::Zero();
  double still_s_ = 0.0;
  bool began_ = false;
};

}  // namespace cavla::cli
