#include "chunk_execution.hpp"

#include <algorithm>
#include <cavla_common/errors.hpp>
#include <cmath>

namespace cavla::cli {

const char* to_string(Execution e) {
  switch (e) {
    case Execution::kClosedLoop:
      return "closed_loop";
    case Execution::kEnsembled:
      return "ensembled";
    case Execution::kOpenLoop:
      return "open_loop";
  }
  return "unknown";
}

std::string execution_suffix(Execution e) {
  if (e == Execution::kClosedLoop) return "";
  return e == Execution::kOpenLoop ? " (open loop)" : " (ensembled)";
}

Execution parse_execution(const std::string& text, const std::string& what) {
  for (const Execution e : {Execution::kClosedLoop, Execution::kEnsembled, Execution::kOpenLoop}) {
    if (text == to_string(e)) return e;
  }
  throw InvalidArgument(what + ": expected closed_loop, ensembled or open_loop, got '" + text + "'");
}

ChunkExecution::ChunkExecution(Execution mode, double period_s) : mode_(mode), period_s_(period_s) {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) {
    throw InvalidArgument("ChunkExecution: period_s = " + std::to_string(period_s) + ": expected > 0 (s)");
  }
}

bool ChunkExecution::plans(double stamp_s) const {
  if (mode_ != Execution::kOpenLoop || !running_) return true;
  return stamp_s + period_s_ >= stamp_s_ + running_->duration_s();
}

void ChunkExecution::sent(Trajectory trajectory, double stamp_s) {
  running_ = std::move(trajectory);
  stamp_s_ = stamp_s;
}

void ChunkExecution::held() { running_.reset(); }

const Trajectory* ChunkExecution::running(double stamp_s) const {
  if (!running_ || stamp_s >= stamp_s_ + running_->duration_s()) return nullptr;
  return &*running_;
}

namespace {

/// What `chunk`, planned at `stamp_s`, says for the instant `t_s`: its waypoints interpolated
/// (positions and gripper linearly, rotations by slerp); nothing outside its waypoints' span.
std::optional<Waypoint> waypoint_at(const ActionChunk& chunk, double stamp_s, double t_s) {
  const std::vector<Waypoint>& w = chunk.waypoints;
  constexpr double kEpsS = 1e-9;
  const double rel_s = t_s - stamp_s;
  if (w.empty() || rel_s < w.front().time_from_start_s - kEpsS || rel_s > w.back().time_from_start_s + kEpsS) {
    return std::nullopt;
  }
  std::size_t k = 0;
  while (k + 1 < w.size() && w[k + 1].time_from_start_s < rel_s) ++k;
  if (k + 1 == w.size()) return w.back();
  const double span_s = w[k + 1].time_from_start_s - w[k].time_from_start_s;
  const double a = span_s > 0.0 ? std::clamp((rel_s - w[k].time_from_start_s) / span_s, 0.0, 1.0) : 0.0;
  Waypoint out = w[k];
  out.time_from_start_s = rel_s;
  const Eigen::Quaterniond q0(w[k].X_BE.linear()), q1(w[k + 1].X_BE.linear());
  out.X_BE.linear() = q0.slerp(a, q1).toRotationMatrix();
  out.X_BE.translation() = (1.0 - a) * w[k].X_BE.translation() + a * w[k + 1].X_BE.translation();
  out.gripper = (1.0 - a) * w[k].gripper + a * w[k + 1].gripper;
  return out;
}

}  // namespace

ChunkEnsemble::ChunkEnsemble(double decay_per_s) : decay_per_s_(decay_per_s) {
  if (!(decay_per_s >= 0.0) || !std::isfinite(decay_per_s)) {
    throw InvalidArgument("ChunkEnsemble: decay_per_s = " + std::to_string(decay_per_s) + ": expected >= 0 (1/s)");
  }
}

ActionChunk ChunkEnsemble::blend(const ActionChunk& chunk, double stamp_s) {
  if (!history_.empty() && stamp_s < history_.back().stamp_s) history_.clear();
  // What ended before this stamp covers none of the new instants.
  while (!history_.empty() &&
         (history_.front().chunk.waypoints.empty() ||
          history_.front().stamp_s + history_.front().chunk.waypoints.back().time_from_start_s < stamp_s)) {
    history_.pop_front();
  }
  ActionChunk out = chunk;
  blended_ = 0;
  for (Waypoint& w : out.waypoints) {
    const double t_s = stamp_s + w.time_from_start_s;
    double total = 1.0, gripper = w.gripper;
    Eigen::Vector3d p = w.X_BE.translation();
    const Eigen::Quaterniond q_new(w.X_BE.linear());
    Eigen::Vector4d q = q_new.coeffs();
    std::size_t used = 0;
    for (const Planned& earlier : history_) {
      const std::optional<Waypoint> e = waypoint_at(earlier.chunk, earlier.stamp_s, t_s);
      if (!e) continue;
      const double weight = std::exp(-decay_per_s_ * (stamp_s - earlier.stamp_s));
      Eigen::Vector4d qe = Eigen::Quaterniond(e->X_BE.linear()).coeffs();
      if (qe.dot(q_new.coeffs()) < 0.0) qe = -qe;  // q and -q are one rotation: average on one side
      p += weight * e->X_BE.translation();
      q += weight * qe;
      gripper += weight * e->gripper;
      total += weight;
      ++used;
    }
    blended_ = std::max(blended_, used);
    w.X_BE.translation() = p / total;
    w.X_BE.linear() = Eigen::Quaterniond(q.normalized()).toRotationMatrix();
    w.gripper = std::clamp(gripper / total, 0.0, 1.0);
  }
  history_.push_back({stamp_s, chunk});
  return out;
}

namespace {
// Stamps are sums of periods: 40 x 0.05 s may fall a rounding short of 2 s.
constexpr double kStampToleranceS = 1e-9;
}  // namespace

StallWatch::StallWatch(Limits limits) : limits_(limits) {
  auto check = [](double v, const char* what) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw InvalidArgument(std::string("StallWatch: ") + what + " = " + std::to_string(v) + ": expected > 0");
    }
  };
  check(limits_.radius_m, "radius_m");
  check(limits_.after_s, "after_s");
}

double StallWatch::update(const Eigen::Vector3d& p_BE, bool hand_open, double stamp_s) {
  const bool was_stall = since_s_ && still_s_ >= limits_.after_s - kStampToleranceS;
  began_ = false;
  if (!hand_open) {
    since_s_.reset();
  } else if (!since_s_ || (p_BE - anchor_B_).norm() > limits_.radius_m) {
    since_s_ = stamp_s;  // a new place to stand: measured from here
    anchor_B_ = p_BE;
  }
  still_s_ = since_s_ ? std::max(0.0, stamp_s - *since_s_) : 0.0;
  if (still_s_ >= limits_.after_s - kStampToleranceS && !was_stall) {
    began_ = true;
  }
  return still_s_;
}

void StallWatch::reset() {
  since_s_.reset();
  still_s_ = 0.0;
  began_ = false;
}

}  // namespace cavla::cli
