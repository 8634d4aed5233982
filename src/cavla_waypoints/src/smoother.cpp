#include "cavla_waypoints/smoother.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <cavla_common/rotation.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <optional>
#include <sstream>

#include "cavla_waypoints/errors.hpp"
#include "cavla_waypoints/validator.hpp"

namespace cavla {
namespace {

/// Every Ipopt solve of the process takes it (see the call).
std::mutex& mumps_mutex() {
  static std::mutex m;
  return m;
}

using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

/// Inverse of the left Jacobian of SO(3): d log(exp(d) R) = J_l^-1(phi) d at phi = log(R).
Eigen::Matrix3d left_jacobian_inverse(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d S = skew(phi);
  if (theta < 1e-6) return Eigen::Matrix3d::Identity() - 0.5 * S + S * S / 12.0;
  const double c = 1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Eigen::Matrix3d::Identity() - 0.5 * S + c * S * S;
}

/// Right Jacobian of SO(3): d/dt exp(r) = exp(r) [J_r(r) r_dot]x, so omega_body = J_r(r) r_dot.
Eigen::Matrix3d right_jacobian(const Eigen::Vector3d& r) {
  const double theta = r.norm();
  const Eigen::Matrix3d S = skew(r);
  if (theta < 1e-6) return Eigen::Matrix3d::Identity() - 0.5 * S + S * S / 6.0;
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / (theta * theta) * S +
         (theta - std::sin(theta)) / (theta * theta * theta) * S * S;
}

/// A sparse linear row: sum coeff * x[var] (+ constant for residuals), bounded by [lo, hi].
struct LinearRow {
  std::vector<std::pair<int, double>> terms;
  double lo = 0.0, hi = 0.0;
  double constant = 0.0;
  int order = 0;  ///< for limit rows: 1 velocity, 2 acceleration, 3 jerk (0 otherwise)
};

/// One attempt at one time scale.
struct Problem {
  // Spline.
  int dim = 0, segments = 0, points = 0;
  double h = 0.0;
  Eigen::Matrix<double, 3, Eigen::Dynamic> start;  // fixed leading control points
  // Waypoints (times already scaled).
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;          // target positions
  std::vector<Eigen::Matrix3d> R;          // target rotations (joint mode)
  std::vector<Eigen::Vector3d> r;          // target rotation vectors (Cartesian mode)
  std::vector<Eigen::VectorXd> q_targets;  // joint targets instead of poses (joint mode, optional)
  double sqrt_wq = 0.0;
  // Limits per coordinate.
  Eigen::VectorXd pos_lo, pos_hi, vel, acc, jerk;
  // Weights.
  double sqrt_wp = 0.0, sqrt_wr = 0.0;
  const RobotModel* robot = nullptr;  // joint mode when set
  // Derived.
  std::vector<LinearRow> constraints;
  std::vector<LinearRow> jerk_residuals;  // linear residuals (jerk and velocity), bounds unused
  Eigen::MatrixXd initial;                // points x dim: the starting point

  int var(int i, int d) const { return i * dim + d; }
  int n() const { return points * dim; }

  // Limit rows are normalized by their limit (bounds [-1, 1]) so that Ipopt sees coefficients
  // of similar size for velocity, acceleration and jerk.
  void build(bool final_chunk, double jerk_weight, double velocity_weight, double posture_weight) {
    constraints.clear();
    jerk_residuals.clear();
    // Posture term toward the current configuration: it resolves the arm's redundancy (the
    // null space, where tracking is flat and a Gauss-Newton step would overshoot) with the least
    // self-motion. Anchoring to the previous plan instead would carry its self-motion along.
    const double sp = std::sqrt(posture_weight);
    for (int i = 3; i < points; ++i) {
      for (int d = 0; d < dim && robot; ++d) {
        jerk_residuals.push_back({{{var(i, d), sp}}, 0.0, 0.0, -sp * start(1, d)});
      }
    }
    const double h2 = h * h, h3 = h2 * h;
    for (int d = 0; d < dim; ++d) {
      for (int i = 0; i + 1 < points; ++i) {
        const double k = 1.0 / (h * vel(d));
        const double sv = std::sqrt(velocity_weight * h);
        jerk_residuals.push_back({{{var(i, d), -k * sv}, {var(i + 1, d), k * sv}}, 0.0, 0.0});
        if (i + 1 <= 2) continue;  // both points fixed by the start state
        constraints.push_back({{{var(i, d), -k}, {var(i + 1, d), k}}, -1.0, 1.0, 0.0, 1});
      }
      for (int i = 0; i + 2 < points; ++i) {
        if (i + 2 <= 2) continue;
        const double k = 1.0 / (h2 * acc(d));
        constraints.push_back({{{var(i, d), k}, {var(i + 1, d), -2.0 * k}, {var(i + 2, d), k}}, -1.0, 1.0, 0.0, 2});
      }
      const double k = 1.0 / (h3 * jerk(d));
      const double scale = std::sqrt(jerk_weight * h);
      for (int i = 0; i + 3 < points; ++i) {
        const std::vector<std::pair<int, double>> terms = {
            {var(i, d), -k}, {var(i + 1, d), 3.0 * k}, {var(i + 2, d), -3.0 * k}, {var(i + 3, d), k}};
        constraints.push_back({terms, -1.0, 1.0, 0.0, 3});
        LinearRow residual;
        for (const auto& [v, c] : terms) residual.terms.push_back({v, c * scale});
        jerk_residuals.push_back(residual);
      }
      if (final_chunk) {  // rest at the end: the last three control points coincide
        constraints.push_back({{{var(points - 3, d), 1.0}, {var(points - 1, d), -1.0}}, 0.0, 0.0});
        constraints.push_back({{{var(points - 2, d), 1.0}, {var(points - 1, d), -1.0}}, 0.0, 0.0});
      }
    }
  }

  /// Tracking residual (6) and its Jacobian with respect to the coordinates (6 x dim) at x.
  void tracking(const Eigen::VectorXd& coords, size_t k, Eigen::VectorXd& res, Eigen::MatrixXd& G) const {
    if (!q_targets.empty()) {  // joint targets (a planned joint path): a linear residual
      res = sqrt_wq * (coords - q_targets[k]);
      G = sqrt_wq * Eigen::MatrixXd::Identity(dim, dim);
      return;
    }
    res.resize(6);
    G.resize(6, dim);
    if (robot) {
      Eigen::Isometry3d X;
      Matrix6X J;
      robot->kinematics(coords, X, J);
      const Eigen::Vector3d phi = rotation_vector_from_quaternion(Eigen::Quaterniond(X.linear() * R[k].transpose()));
      res.head<3>() = sqrt_wp * (X.translation() - p[k]);
      res.tail<3>() = sqrt_wr * phi;
      G.topRows<3>() = sqrt_wp * J.bottomRows<3>();
      G.bottomRows<3>() = sqrt_wr * left_jacobian_inverse(phi) * J.topRows<3>();
    } else {
      res.head<3>() = sqrt_wp * (coords.head<3>() - p[k]);
      res.tail<3>() = sqrt_wr * (coords.tail<3>() - r[k]);
      G.setZero();
      G.leftCols<3>().topRows<3>() = sqrt_wp * Eigen::Matrix3d::Identity();
      G.rightCols<3>().bottomRows<3>() = sqrt_wr * Eigen::Matrix3d::Identity();
    }
  }
};

/// Ipopt's view of a Problem. Gauss-Newton Hessian: 2 sum J_r^T J_r over all residuals.
class SplineNlp : public Ipopt::TNLP {
 public:
  /// `rows`: the constraints of `pb` to enforce; `bounds`: whether to enforce position bounds;
  /// `x0`: the starting point (points x dim).
  SplineNlp(const Problem& pb, std::vector<int> rows, bool bounds, const Eigen::MatrixXd& x0)
      : p_(&pb), rows_(std::move(rows)), bounds_(bounds), x0_(x0) {
    hessian_structure(pb, hess_index_, hess_rows_, hess_cols_);
    solution_ = x0_;
  }

  /// Whether `pb` with these rows and bounds has exactly this NLP's structure, so that Ipopt
  /// can re-solve it with the objects (and MUMPS analysis) of the previous solve.
  bool same_structure(const Problem& pb, const std::vector<int>& rows, bool bounds) const {
    if (pb.n() != p_->n() || rows != rows_ || bounds != bounds_) return false;
    for (size_t j = 0; j < rows.size(); ++j) {
      const auto& a = pb.constraints[static_cast<size_t>(rows[j])].terms;
      const auto& b = row(static_cast<Ipopt::Index>(j)).terms;
      if (a.size() != b.size()) return false;
      for (size_t k = 0; k < a.size(); ++k) {
        if (a[k].first != b[k].first) return false;
      }
    }
    Eigen::MatrixXi index;
    std::vector<Ipopt::Index> r, c;
    hessian_structure(pb, index, r, c);
    return r == hess_rows_ && c == hess_cols_;
  }

  /// Points this NLP at a new problem of the same structure.
  void reset(const Problem& pb, const Eigen::MatrixXd& x0) {
    p_ = &pb;
    x0_ = x0;
    solution_ = x0;
    evaluated_ = false;
  }

  static void hessian_structure(const Problem& pb, Eigen::MatrixXi& index, std::vector<Ipopt::Index>& rows,
                                std::vector<Ipopt::Index>& cols) {
    const int n = pb.n();
    rows.clear();
    cols.clear();
    index = Eigen::MatrixXi::Constant(n, n, -1);
    auto add = [&](int a, int b) {
      const int r = std::max(a, b), c = std::min(a, b);
      if (index(r, c) < 0) {
        index(r, c) = static_cast<int>(rows.size());
        rows.push_back(r);
        cols.push_back(c);
      }
    };
    for (const auto& row : pb.jerk_residuals) {
      for (const auto& a : row.terms) {
        for (const auto& b : row.terms) add(a.first, b.first);
      }
    }
    for (double tk : pb.t) {
      int first;
      double w[4];
      CubicBSpline::basis(tk, pb.h, pb.segments, 0, first, w);
      for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
          for (int a = 0; a < pb.dim; ++a) {
            for (int b = 0; b < pb.dim; ++b) add(pb.var(first + i, a), pb.var(first + j, b));
          }
        }
      }
    }
  }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac, Ipopt::Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = p_->n();
    m = static_cast<Ipopt::Index>(rows_.size());
    nnz_jac = 0;
    for (int r : rows_) nnz_jac += static_cast<Ipopt::Index>(p_->constraints[static_cast<size_t>(r)].terms.size());
    nnz_h = static_cast<Ipopt::Index>(hess_rows_.size());
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    for (int i = 0; i < p_->points; ++i) {
      for (int d = 0; d < p_->dim; ++d) {
        const int v = p_->var(i, d);
        if (i < 3) {
          x_l[v] = x_u[v] = p_->start(i, d);  // fixed: Ipopt treats them as parameters
        } else {
          x_l[v] = bounds_ ? p_->pos_lo(d) : -2e19;  // Ipopt reads |bound| >= 1e19 as none
          x_u[v] = bounds_ ? p_->pos_hi(d) : 2e19;
        }
      }
    }
    for (Ipopt::Index j = 0; j < m; ++j) {
      g_l[j] = row(j).lo;
      g_u[j] = row(j).hi;
    }
    return true;
  }

  bool get_starting_point(Ipopt::Index, bool init_x, Ipopt::Number* x, bool, Ipopt::Number*, Ipopt::Number*,
                          Ipopt::Index, bool, Ipopt::Number*) override {
    if (!init_x) return false;
    for (int i = 0; i < p_->points; ++i) {
      for (int d = 0; d < p_->dim; ++d) {
        const double v = bounds_ ? std::clamp(x0_(i, d), p_->pos_lo(d), p_->pos_hi(d)) : x0_(i, d);
        x[p_->var(i, d)] = i < 3 ? p_->start(i, d) : v;
      }
    }
    return true;
  }

  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number& f) override {
    update(n, x, new_x);
    f = f_;
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number* g) override {
    update(n, x, new_x);
    std::copy(grad_.data(), grad_.data() + n, g);
    return true;
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    for (Ipopt::Index j = 0; j < m; ++j) {
      double s = 0.0;
      for (const auto& [v, c] : row(j).terms) s += c * x[v];
      g[j] = s;
    }
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index, Ipopt::Index* rows,
                  Ipopt::Index* cols, Ipopt::Number* values) override {
    Ipopt::Index k = 0;
    for (size_t j = 0; j < rows_.size(); ++j) {
      for (const auto& [v, c] : row(static_cast<Ipopt::Index>(j)).terms) {
        if (values) {
          values[k] = c;
        } else {
          rows[k] = static_cast<Ipopt::Index>(j);
          cols[k] = v;
        }
        ++k;
      }
    }
    return true;
  }

  bool eval_h(Ipopt::Index n, const Ipopt::Number* x, bool new_x, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index nele, Ipopt::Index* rows, Ipopt::Index* cols,
              Ipopt::Number* values) override {
    if (!values) {
      for (Ipopt::Index k = 0; k < nele; ++k) {
        rows[k] = hess_rows_[static_cast<size_t>(k)];
        cols[k] = hess_cols_[static_cast<size_t>(k)];
      }
      return true;
    }
    update(n, x, new_x);
    for (Ipopt::Index k = 0; k < nele; ++k) values[k] = obj_factor * hess_[static_cast<size_t>(k)];
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    solution_.resize(p_->points, p_->dim);
    for (int i = 0; i < p_->points; ++i) {
      for (int d = 0; d < p_->dim; ++d) solution_(i, d) = x[p_->var(i, d)];
    }
  }

  const Eigen::MatrixXd& solution() const { return solution_; }
  /// Ipopt stops (User_Requested_Stop) at the first iteration past it.
  void set_deadline(std::optional<std::chrono::steady_clock::time_point> d) { deadline_ = d; }

  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    return !deadline_ || std::chrono::steady_clock::now() < *deadline_;
  }

 private:
  std::optional<std::chrono::steady_clock::time_point> deadline_;
  // Objective, gradient and Gauss-Newton Hessian at x, computed once per new point.
  // Ipopt's new_x flag refers to any evaluation (eval_g included), so compare x itself.
  void update(Ipopt::Index n, const Ipopt::Number* x, bool) {
    if (evaluated_ && std::equal(x, x + n, last_x_.data())) return;
    evaluated_ = true;
    last_x_.assign(x, x + n);
    f_ = 0.0;
    grad_.setZero(n);
    hess_.assign(hess_rows_.size(), 0.0);
    auto hess_add = [&](int a, int b, double v) {
      if (a < b) return;  // lower triangle only; callers visit both orders
      hess_[static_cast<size_t>(hess_index_(a, b))] += v;
    };
    for (const auto& row : p_->jerk_residuals) {
      double res = row.constant;
      for (const auto& [v, c] : row.terms) res += c * x[v];
      f_ += res * res;
      for (const auto& [va, ca] : row.terms) {
        grad_(va) += 2.0 * res * ca;
        for (const auto& [vb, cb] : row.terms) hess_add(va, vb, 2.0 * ca * cb);
      }
    }
    Eigen::VectorXd coords(p_->dim);
    Eigen::VectorXd res;
    Eigen::MatrixXd G;
    for (size_t k = 0; k < p_->t.size(); ++k) {
      int first;
      double w[4];
      CubicBSpline::basis(p_->t[k], p_->h, p_->segments, 0, first, w);
      coords.setZero();
      for (int i = 0; i < 4; ++i) {
        for (int d = 0; d < p_->dim; ++d) coords(d) += w[i] * x[p_->var(first + i, d)];
      }
      p_->tracking(coords, k, res, G);
      f_ += res.squaredNorm();
      const Eigen::VectorXd g = 2.0 * G.transpose() * res;
      const Eigen::MatrixXd GtG = 2.0 * G.transpose() * G;
      for (int i = 0; i < 4; ++i) {
        for (int a = 0; a < p_->dim; ++a) {
          grad_(p_->var(first + i, a)) += w[i] * g(a);
          for (int j = 0; j < 4; ++j) {
            for (int b = 0; b < p_->dim; ++b) {
              hess_add(p_->var(first + i, a), p_->var(first + j, b), w[i] * w[j] * GtG(a, b));
            }
          }
        }
      }
    }
  }

  const LinearRow& row(Ipopt::Index j) const {
    return p_->constraints[static_cast<size_t>(rows_[static_cast<size_t>(j)])];
  }

  const Problem* p_;
  std::vector<int> rows_;
  bool bounds_;
  Eigen::MatrixXd x0_;
  Eigen::MatrixXi hess_index_;
  std::vector<Ipopt::Index> hess_rows_, hess_cols_;
  bool evaluated_ = false;
  std::vector<double> last_x_;
  double f_ = 0.0;
  Eigen::VectorXd grad_;
  std::vector<double> hess_;
  Eigen::MatrixXd solution_;
};

void check_finite(const Eigen::VectorXd& v, const char* what, int expected) {
  if (v.size() != expected) {
    throw WaypointsError(std::string("smoothing request: current ") + what + " has " + std::to_string(v.size()) +
                         " entries, expected " + std::to_string(expected));
  }
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v(i))) {
      std::ostringstream s;
      s << "smoothing request: current " << what << "[" << i << "] = " << v(i) << " is not finite";
      throw WaypointsError(s.str());
    }
  }
}

/// Bad input throws, for smooth() and follow_targets() alike.
void check_request(const SmoothingRequest& req, const RobotModel& robot) {
  const Limits& L = robot.limits();
  const SmoothingOptions& o = req.options;
  const bool joint = o.mode == SmoothingMode::kJoint;
  const int dim = joint ? robot.num_joints() : 6;
  if (req.chunk.waypoints.empty()) throw WaypointsError("smoothing request: the chunk has no waypoints");
  try {
    req.chunk.validate();
  } catch (const InvalidArgument& e) {
    throw WaypointsError(std::string("smoothing request: ") + e.what());
  }
  check_finite(req.current.position, "position", dim);
  check_finite(req.current.velocity, "velocity", dim);
  check_finite(req.current.acceleration, "acceleration", dim);
  if (!(o.max_waypoint_error_m > 0.0) || !(o.max_waypoint_error_rad > 0.0)) {
    throw WaypointsError("smoothing options: max_waypoint_error_m and max_waypoint_error_rad must be > 0, got " +
                         std::to_string(o.max_waypoint_error_m) + " and " + std::to_string(o.max_waypoint_error_rad));
  }
  if (!(o.output_period_s > 0.0) || o.knots_per_waypoint < 1 || !(o.max_time_scale >= 1.0)) {
    throw WaypointsError(
        "smoothing options: output_period_s must be > 0, knots_per_waypoint >= 1, max_time_scale >= 1");
  }

  if (joint) {
    const double half_range = 0.5 * (L.position_max_rad - L.position_min_rad).minCoeff();
    if (!(o.position_margin_rad >= 0.0) || o.position_margin_rad >= half_range) {
      throw WaypointsError("smoothing options: position_margin_rad must be in [0, " + std::to_string(half_range) +
                           ") rad (half the narrowest joint range), got " + std::to_string(o.position_margin_rad));
    }
  }
  if (!req.joint_targets.empty()) {
    if (!joint || req.joint_targets.size() != req.chunk.waypoints.size()) {
      throw WaypointsError("smoothing request: joint_targets need joint mode and one entry per waypoint");
    }
    for (size_t k = 0; k < req.joint_targets.size(); ++k) {
      if (req.joint_targets[k].size() != dim || !req.joint_targets[k].allFinite()) {
        throw WaypointsError("smoothing request: joint target " + std::to_string(k) + " must have " +
                             std::to_string(dim) + " finite entries");
      }
    }
  }
}

/// The time stretches tried in turn: x1.25, 1.5, 2, 3, 4, then by x1.5, and max_time_scale
/// last when it is larger. Those past max_time_scale (below 4) are for the caller to skip.
std::vector<double> time_scales(double max_time_scale) {
  std::vector<double> scales = {1.0, 1.25, 1.5, 2.0, 3.0, 4.0};
  while (scales.back() * 1.5 <= max_time_scale) scales.push_back(scales.back() * 1.5);
  if (max_time_scale > scales.back()) scales.push_back(max_time_scale);
  return scales;
}

/// The pose a spline's coordinates stand for: forward kinematics in joint mode; in Cartesian
/// mode [p; r], r the rotation vector relative to R_ref.
Eigen::Isometry3d pose_of(const Eigen::VectorXd& c, const RobotModel& robot, bool joint, const Eigen::Matrix3d& R_ref) {
  if (joint) return robot.forward_kinematics(c);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R_ref * quaternion_from_rotation_vector(c.tail<3>()).toRotationMatrix();
  X.translation() = c.head<3>();
  return X;
}

/// How far a spline passes from the chunk's waypoints at their (scaled) times `times_s`.
struct TrackingError {
  double position_m = 0.0;
  double rotation_rad = 0.0;
  std::size_t worst = 0;  ///< the waypoint of the largest position error
};

TrackingError tracking_error(const CubicBSpline& spline, const RobotModel& robot, bool joint,
                             const Eigen::Matrix3d& R_ref, const ActionChunk& chunk,
                             const std::vector<double>& times_s) {
  TrackingError e;
  for (std::size_t k = 0; k < times_s.size(); ++k) {
    const Eigen::Isometry3d X = pose_of(spline.evaluate(times_s[k]).position, robot, joint, R_ref);
    const Eigen::Isometry3d& W = chunk.waypoints[k].X_BE;
    const double ep = (X.translation() - W.translation()).norm();
    if (ep > e.position_m) e.worst = k;
    e.position_m = std::max(e.position_m, ep);
    e.rotation_rad = std::max(e.rotation_rad, rotation_error(W.linear(), X.linear()).norm());
  }
  return e;
}

/// Dense samples of a spline at the controller rate. The gripper command at t is that of the
/// last waypoint at or before t (`times_s`, the waypoints' scaled times), the start's before.
Trajectory sample_trajectory(const CubicBSpline& spline, const RobotModel& robot, bool joint,
                             const Eigen::Matrix3d& R_ref, const SmoothingRequest& req,
                             const std::vector<double>& times_s) {
  const double period_s = req.options.output_period_s;
  Trajectory traj;
  traj.sample_period_s = period_s;
  if (joint) traj.joint_names = robot.joint_names();
  const int samples = static_cast<int>(std::llround(spline.duration_s() / period_s)) + 1;
  traj.samples.reserve(static_cast<size_t>(samples));
  Eigen::Isometry3d X;
  Matrix6X J;
  for (int i = 0; i < samples; ++i) {
    const double t = std::min(i * period_s, spline.duration_s());
    const SplineState s = spline.evaluate(t);
    TrajectorySample out;
    out.t_s = t;
    if (joint) {
      out.q = s.position;
      out.dq = s.velocity;
      out.ddq = s.acceleration;
      robot.kinematics(s.position, X, J);
      out.X_BE = X;
      out.V_BE = J * s.velocity;
    } else {
      out.X_BE = pose_of(s.position, robot, joint, R_ref);
      out.V_BE.head<3>() = R_ref * right_jacobian(s.position.tail<3>()) * s.velocity.tail<3>();
      out.V_BE.tail<3>() = s.velocity.head<3>();
    }
    out.gripper = req.current.gripper;
    for (size_t k = 0; k < times_s.size(); ++k) {
      if (times_s[k] <= t + 1e-12) out.gripper = req.chunk.waypoints[k].gripper;
    }
    traj.samples.push_back(std::move(out));
  }
  return traj;
}
}  // namespace

const char* to_string(SmoothingMode m) { return m == SmoothingMode::kJoint ? "joint" : "cartesian"; }

SmoothingMode smoothing_mode_from_string(const std::string& s) {
  if (s == "joint") return SmoothingMode::kJoint;
  if (s == "cartesian") return SmoothingMode::kCartesian;
  throw WaypointsError("smoothing mode '" + s + "': expected joint or cartesian");
}

const char* to_string(SmoothingStatus s) {
  switch (s) {
    case SmoothingStatus::kSolved:
      return "solved";
    case SmoothingStatus::kSlowedDown:
      return "slowed_down";
    case SmoothingStatus::kInfeasible:
      return "infeasible";
    case SmoothingStatus::kFailed:
      return "failed";
    case SmoothingStatus::kTimedOut:
      return "timed_out";
  }
  return "unknown";
}

SmoothingStart SmoothingRequest::joint_state(const Eigen::VectorXd& q, const Eigen::VectorXd& dq,
                                             const Eigen::VectorXd& ddq, double gripper) {
  return {q, dq, ddq, Eigen::Quaterniond::Identity(), gripper};
}

SmoothingStart SmoothingRequest::cartesian_state(const Eigen::Isometry3d& X_BE, const Vector6d& V_BE, double gripper) {
  SmoothingStart s;
  s.reference = canonical(Eigen::Quaterniond(X_BE.linear()));
  s.position.resize(6);
  s.position << X_BE.translation(), Eigen::Vector3d::Zero();
  s.velocity.resize(6);
  // At r = 0 the rotation-vector rate is the angular velocity in the reference frame.
  s.velocity << V_BE.tail<3>(), s.reference.toRotationMatrix().transpose() * V_BE.head<3>();
  s.acceleration = Eigen::VectorXd::Zero(6);
  s.gripper = gripper;
  return s;
}

SmoothingStart SmoothingResult::state_at(double t_s, double gripper) const {
  const SplineState s = spline.evaluate(t_s);
  return {s.position, s.velocity, s.acceleration, reference, gripper};
}

struct WaypointSmoother::Impl {
  RobotModel robot;
  // Created once: building an IpoptApplication registers every Ipopt option, which costs more
  // than solving a chunk. This is why a smoother must not be shared between threads.
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<SplineNlp> last_nlp;  // re-solved in place when the next problem has its structure
  bool app_ok = false;
  int max_iterations = -1;
  double tolerance = -1.0;
  bool monotone = false;
  int cold_qp_set = -1;  // whether the options are set for a cold convex QP (-1: not set yet)

  // Freeing the application frees its MUMPS instance, global state like a solve (see smooth()):
  // another thread's solve crashed in it ("double free or corruption").
  ~Impl() {
    const std::lock_guard<std::mutex> one_at_a_time(mumps_mutex());
    last_nlp = nullptr;
    app = nullptr;
  }

  /// The application, its options set for `o`; `cold_qp`: for a convex QP without a warm start
  /// (Mehrotra's predictor-corrector, see smooth()).
  Ipopt::IpoptApplication* ipopt(const SmoothingOptions& o, bool cold_qp) {
    if (!IsValid(app)) {
      app = IpoptApplicationFactory();
      app->Options()->SetIntegerValue("print_level", std::getenv("CAVLA_IPOPT_PRINT") ? 5 : 0);
      app->Options()->SetStringValue("sb", "yes");
      app->Options()->SetStringValue("hessian_approximation", "exact");
      app->Options()->SetStringValue("mu_strategy", "adaptive");
      app->Options()->SetNumericValue("acceptable_tol", 1e-4);
      app->Options()->SetIntegerValue("acceptable_iter", 4);
      // Ipopt's default lets MUMPS reserve 10x its estimate; for these small systems the
      // allocation (and its page faults) cost more than the factorization itself.
      app->Options()->SetIntegerValue("mumps_mem_percent", 50);
      if (std::getenv("CAVLA_IPOPT_DERIVATIVE_TEST")) app->Options()->SetStringValue("derivative_test", "first-order");
      app_ok = app->Initialize() == Ipopt::Solve_Succeeded;
    }
    if (o.max_iterations != max_iterations || o.tolerance != tolerance || o.monotone_barrier != monotone ||
        static_cast<int>(cold_qp) != cold_qp_set) {
      app->Options()->SetNumericValue("tol", o.tolerance);
      app->Options()->SetIntegerValue("max_iter", o.max_iterations);
      app->Options()->SetStringValue("mehrotra_algorithm", cold_qp ? "yes" : "no");
      // Mehrotra's method picks its own barrier updates (adaptive, probing oracle).
      const bool monotone_mu = o.monotone_barrier && !cold_qp;
      app->Options()->SetStringValue("mu_strategy", monotone_mu ? "monotone" : "adaptive");
      app->Options()->SetNumericValue("mu_init", monotone_mu ? 1e-3 : 0.1);  // 0.1: Ipopt's default
      max_iterations = o.max_iterations;
      tolerance = o.tolerance;
      monotone = o.monotone_barrier;
      cold_qp_set = cold_qp;
      // A re-solve keeps the algorithm Ipopt built for the previous options: build it anew.
      last_nlp = Ipopt::SmartPtr<SplineNlp>();
    }
    return app_ok ? GetRawPtr(app) : nullptr;
  }
};

WaypointSmoother::WaypointSmoother(RobotModel robot)
    : impl_(new Impl{std::move(robot), {}, {}, false, -1, -1.0, false, -1}) {}  // in place: Impl is not movable
WaypointSmoother::~WaypointSmoother() = default;
WaypointSmoother::WaypointSmoother(WaypointSmoother&&) noexcept = default;
WaypointSmoother& WaypointSmoother::operator=(WaypointSmoother&&) noexcept = default;
const RobotModel& WaypointSmoother::robot() const { return impl_->robot; }

SmoothingResult WaypointSmoother::smooth(const SmoothingRequest& req) const {
  const auto t0 = std::chrono::steady_clock::now();
  const RobotModel& robot = impl_->robot;
  const Limits& L = robot.limits();
  const SmoothingOptions& o = req.options;
  const bool joint = o.mode == SmoothingMode::kJoint;
  const int dim = joint ? robot.num_joints() : 6;

  check_request(req, robot);

  Problem pb;
  pb.dim = dim;
  pb.h = req.chunk.period_s / o.knots_per_waypoint;
  pb.start =
      CubicBSpline::start_control_points(req.current.position, req.current.velocity, req.current.acceleration, pb.h);
  pb.sqrt_wp = std::sqrt(o.position_weight_per_m2);
  pb.sqrt_wr = std::sqrt(o.rotation_weight_per_rad2);
  pb.sqrt_wq = std::sqrt(o.joint_weight_per_rad2);
  pb.q_targets = req.joint_targets;
  const Eigen::Matrix3d R_ref = req.current.reference.normalized().toRotationMatrix();
  if (joint) {
    pb.robot = &robot;
    pb.pos_lo = L.position_min_rad.array() + o.position_margin_rad;
    pb.pos_hi = L.position_max_rad.array() - o.position_margin_rad;
    pb.vel = L.velocity_rad_s;
    pb.acc = L.acceleration_rad_s2;
    pb.jerk = L.jerk_rad_s3;
  } else {
    const double k = 1.0 / std::sqrt(3.0);  // per-axis bound that bounds the norm
    pb.pos_lo.resize(6);
    pb.pos_hi.resize(6);
    pb.pos_lo << L.workspace_min_m, Eigen::Vector3d::Constant(-2.0 * M_PI);
    pb.pos_hi << L.workspace_max_m, Eigen::Vector3d::Constant(2.0 * M_PI);
    pb.vel = (Eigen::VectorXd(6) << Eigen::Vector3d::Constant(k * L.cartesian_speed_m_s),
              Eigen::Vector3d::Constant(k * o.angular_speed_rad_s))
                 .finished();
    pb.acc = (Eigen::VectorXd(6) << Eigen::Vector3d::Constant(k * L.cartesian_acceleration_m_s2),
              Eigen::Vector3d::Constant(k * o.angular_acceleration_rad_s2))
                 .finished();
    pb.jerk = (Eigen::VectorXd(6) << Eigen::Vector3d::Constant(k * L.cartesian_jerk_m_s3),
               Eigen::Vector3d::Constant(k * o.angular_jerk_rad_s3))
                  .finished();
  }
  for (const Waypoint& w : req.chunk.waypoints) {
    pb.p.push_back(w.X_BE.translation());
    pb.R.push_back(w.X_BE.linear());
    pb.r.push_back(rotation_vector_from_quaternion(Eigen::Quaterniond(R_ref.transpose() * w.X_BE.linear())));
  }

  // Initial guess in the mode's coordinates at each waypoint (IK chain in joint mode).
  std::vector<Eigen::VectorXd> guess;
  if (!req.warm_start) {
    if (joint) {
      // IK's best attempt even where it did not converge: it is only a starting point.
      guess = req.joint_targets.empty() ? chained_ik(robot, req.current.position, req.chunk) : req.joint_targets;
    } else {
      for (size_t k = 0; k < req.chunk.waypoints.size(); ++k) {
        Eigen::VectorXd c(6);
        c << pb.p[k], pb.r[k];
        guess.push_back(c);
      }
    }
  }

  SmoothingResult result;
  result.mode = o.mode;
  result.reference = req.current.reference.normalized();
  const std::vector<double> scales = time_scales(o.max_time_scale);
  std::string last_reason;  // why the last attempt did not meet limits and tracking
  std::string failure;      // why the solver itself failed
  // The time stretch that the unconstrained (pass 0) solution of the first attempt would need:
  // velocity scales with 1/s, acceleration with 1/s^2, jerk with 1/s^3. Attempts below it are
  // skipped, and a need beyond max_time_scale is refused at once.
  double needed_scale = 1.0;
  // Ipopt's own max_cpu_time counts process CPU time across solves; a wall-clock deadline
  // checked at every iteration is what a loop's period needs.
  using clock = std::chrono::steady_clock;
  std::optional<clock::time_point> deadline;
  bool timed_out = false;
  if (o.time_budget_s)
    deadline = t0 + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(*o.time_budget_s));
  for (double scale : scales) {
    if (scale > o.max_time_scale + 1e-12) break;
    if (deadline && clock::now() >= *deadline) {
      timed_out = true;
      break;
    }
    if (scale < needed_scale * 0.999 && scale != scales.back()) continue;
    const double duration = req.chunk.waypoints.back().time_from_start_s * scale;
    pb.segments = std::max(1, static_cast<int>(std::ceil(duration / pb.h - 1e-9)));
    pb.points = pb.segments + 3;
    pb.t.clear();
    for (const Waypoint& w : req.chunk.waypoints) pb.t.push_back(w.time_from_start_s * scale);

    pb.initial.resize(pb.points, dim);
    for (int i = 0; i < pb.points; ++i) {
      // A control point sits roughly at the curve value at knot i - 1.
      const double ti = (i - 1) * pb.h;
      if (req.warm_start) {
        const CubicBSpline& w = *req.warm_start;
        const double shift = req.warm_start_offset_s / w.knot_spacing_s();
        const int m = static_cast<int>(std::lround(shift));
        if (std::abs(w.knot_spacing_s() - pb.h) < 1e-12 && std::abs(shift - m) < 1e-9 &&
            i + m < w.control_points().rows()) {
          // Same knots, shifted by whole intervals: the previous control points are exact.
          pb.initial.row(i) = w.control_points().row(i + m);
        } else {
          pb.initial.row(i) = w.evaluate(req.warm_start_offset_s + ti).position.transpose();
        }
      } else {
        Eigen::VectorXd c = guess.back();
        double prev_t = 0.0;
        Eigen::VectorXd prev = req.current.position;
        for (size_t k = 0; k < guess.size(); ++k) {
          if (ti <= pb.t[k]) {
            const double a = std::clamp((ti - prev_t) / std::max(1e-9, pb.t[k] - prev_t), 0.0, 1.0);
            c = (1.0 - a) * prev + a * guess[k];
            break;
          }
          prev_t = pb.t[k];
          prev = guess[k];
        }
        pb.initial.row(i) = c.transpose();
      }
    }

    pb.build(o.final_chunk, o.jerk_weight, o.velocity_weight, o.posture_weight_per_rad2);
    // Joint targets make the problem a convex QP (linear residuals, linear limits). Solved from
    // scratch (a chunk from a standstill), Mehrotra's predictor-corrector cuts the tail of the
    // monotone barrier: on 150 seeded chunks two periods ahead of an arm at rest, p90 26 against
    // 44 iterations, p99 50 against 70 ms. A warm start from the running trajectory is another
    // matter: the monotone barrier from a small mu re-solves it in one or two iterations, where
    // Mehrotra's method, which pushes its start into the interior, takes seven.
    const bool cold_qp = joint && !pb.q_targets.empty() && !req.warm_start;
    Ipopt::IpoptApplication* app = impl_->ipopt(o, cold_qp);
    if (!app) {
      failure = "Ipopt could not be initialized";
      break;
    }
    // Constraint screening: solve with the equalities only, then add the limit rows that the
    // solution violates or nearly reaches, and solve again. A solution of a relaxed problem
    // that meets every limit is optimal for the full problem; most chunks need one pass. After
    // kScreeningPasses rounds a violation brings in every row at once. Screening pays: an
    // iteration with all 168 rows of a chunk costs about twice one with the dozen active ones.
    std::vector<int> rows;
    for (size_t j = 0; j < pb.constraints.size(); ++j) {
      if (pb.constraints[j].lo == pb.constraints[j].hi) rows.push_back(static_cast<int>(j));
    }
    constexpr int kScreeningPasses = 2;  // then every row and bound
    std::vector<char> enabled(pb.constraints.size(), 0);
    for (int j : rows) enabled[static_cast<size_t>(j)] = 1;
    bool bounds = false;
    Eigen::MatrixXd x0 = pb.initial;
    Ipopt::ApplicationReturnStatus status = Ipopt::Solve_Succeeded;
    Eigen::MatrixXd solution;
    for (int pass = 0;; ++pass) {
      Ipopt::SmartPtr<SplineNlp>& nlp = impl_->last_nlp;
      const bool reuse = IsValid(nlp) && nlp->same_structure(pb, rows, bounds);
      if (reuse) {
        nlp->reset(pb, x0);
      } else {
        nlp = new SplineNlp(pb, rows, bounds, x0);
      }
      nlp->set_deadline(deadline);
      const Ipopt::SmartPtr<Ipopt::TNLP> tnlp(GetRawPtr(nlp));
      {
        // Debian's sequential MUMPS keeps global state: one solve at a time in the process
        // (the loop's reach plans on a worker thread; SolvesInTwoThreadsAtOnce crashed without).
        const std::lock_guard<std::mutex> one_at_a_time(mumps_mutex());
        status = reuse ? app->ReOptimizeTNLP(tnlp) : app->OptimizeTNLP(tnlp);
      }
      if (IsValid(app->Statistics())) result.iterations += app->Statistics()->IterationCount();
      if (status != Ipopt::Solve_Succeeded && status != Ipopt::Solved_To_Acceptable_Level) break;
      solution = nlp->solution();
      if (pass == 0 && scale == scales.front()) {
        for (const auto& row : pb.constraints) {
          if (row.order == 0) continue;
          double v = 0.0;
          for (const auto& [var, c] : row.terms) v += c * solution(var / dim, var % dim);
          needed_scale = std::max(needed_scale, std::pow(std::abs(v), 1.0 / row.order));
        }
      }
      const bool all = rows.size() == pb.constraints.size() && bounds;
      if (all) break;
      // Rows are normalized to [-1, 1]: near-active ones join too, to avoid ping-pong. A relaxed
      // solution that meets every limit is optimal for the full problem: done. Past the
      // screening passes, a violation brings in every row and bound.
      std::vector<int> violated;
      for (size_t j = 0; j < pb.constraints.size(); ++j) {
        if (enabled[j]) continue;
        double v = 0.0;
        for (const auto& [var, c] : pb.constraints[j].terms) v += c * solution(var / dim, var % dim);
        if (std::abs(v) > 0.9) violated.push_back(static_cast<int>(j));
      }
      bool out_of_bounds = false;
      for (int i = 3; i < pb.points && !bounds && !out_of_bounds; ++i) {
        for (int d = 0; d < dim; ++d) out_of_bounds |= solution(i, d) < pb.pos_lo(d) || solution(i, d) > pb.pos_hi(d);
      }
      const bool added = !violated.empty() || out_of_bounds;
      if (added && pass >= kScreeningPasses) {
        violated.clear();
        for (size_t j = 0; j < pb.constraints.size(); ++j) {
          if (!enabled[j]) violated.push_back(static_cast<int>(j));
        }
        out_of_bounds = true;
      }
      for (int j : violated) {
        enabled[static_cast<size_t>(j)] = 1;
        rows.push_back(j);
      }
      bounds |= out_of_bounds;
      if (!added) break;
      x0 = solution;
    }
    if (status == Ipopt::Infeasible_Problem_Detected) {
      last_reason = "the limits cannot be met from the current state (Ipopt: infeasible)";
      continue;
    }
    if (status != Ipopt::Solve_Succeeded && status != Ipopt::Solved_To_Acceptable_Level) {
      if (status == Ipopt::User_Requested_Stop) {
        timed_out = true;
        // The iterate so far: a warm start for the caller's next try at nearly this problem.
        const Ipopt::SmartPtr<SplineNlp>& nlp = impl_->last_nlp;
        if (IsValid(nlp) && nlp->solution().rows() == pb.points) result.spline = CubicBSpline(nlp->solution(), pb.h);
        break;  // no time left for another attempt
      }
      failure = status == Ipopt::Maximum_Iterations_Exceeded
                    ? "Ipopt reached the iteration limit"
                    : "Ipopt returned status " + std::to_string(static_cast<int>(status));
      continue;
    }
    CubicBSpline spline(solution, pb.h);

    // Tracking error at the waypoints; too large means the timing is too tight for the limits.
    const TrackingError err = tracking_error(spline, robot, joint, R_ref, req.chunk, pb.t);
    const double max_p = err.position_m, max_r = err.rotation_rad;
    const size_t worst = err.worst;
    result.max_position_error_m = max_p;
    result.max_rotation_error_rad = max_r;
    if (max_p > o.max_waypoint_error_m || max_r > o.max_waypoint_error_rad) {
      std::ostringstream s;
      s << "waypoint " << worst << " missed by " << max_p * 1e3 << " mm / " << max_r * 180.0 / M_PI
        << " deg within the limits at time scale " << scale;
      if (needed_scale > o.max_time_scale) {
        s << "; the waypoints need about x" << needed_scale << " of their timing, more than max_time_scale "
          << o.max_time_scale;
        last_reason = s.str();
        break;
      }
      last_reason = s.str();
      result.spline = spline;
      continue;
    }

    // Dense samples at the controller rate.
    result.time_scale = scale;
    result.spline = spline;
    result.status = scale > 1.0 ? SmoothingStatus::kSlowedDown : SmoothingStatus::kSolved;
    result.message.clear();
    result.trajectory = sample_trajectory(spline, robot, joint, R_ref, req, pb.t);
    Trajectory& traj = result.trajectory;
    // The spline meets the joint limits by construction; the TCP speed and the workspace are
    // checked on the dense samples. Too fast: stretch time. Outside the workspace: refuse.
    const ValidationResult check =
        validate_trajectory(traj, L,
                            joint ? std::optional<JointStart>(JointStart{req.current.position, req.current.velocity,
                                                                         req.current.acceleration})
                                  : std::nullopt);
    if (!check.valid) {
      last_reason = "the smoothed trajectory fails validation: " + check.message();
      traj.samples.clear();
      result.status = SmoothingStatus::kInfeasible;
      if (check.violation->quantity == "workspace" || check.violation->quantity == "position") break;
      continue;
    }
    break;
  }
  if (timed_out) {
    result.status = SmoothingStatus::kTimedOut;
    std::ostringstream m;
    m << "over the time budget of " << *o.time_budget_s * 1e3 << " ms";
    if (!last_reason.empty()) m << " (before that: " << last_reason << ")";
    result.message = m.str();
    result.trajectory.samples.clear();
  } else if (!result.ok()) {
    result.status = last_reason.empty() ? SmoothingStatus::kFailed : SmoothingStatus::kInfeasible;
    result.message = last_reason.empty() ? failure : last_reason;
  }
  result.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

SmoothingResult WaypointSmoother::follow_targets(const SmoothingRequest& req) const {
  const auto t0 = std::chrono::steady_clock::now();
  const RobotModel& robot = impl_->robot;
  check_request(req, robot);
  const SmoothingOptions& o = req.options;
  if (o.mode != SmoothingMode::kJoint || req.joint_targets.empty()) {
    throw WaypointsError("follow_targets: needs joint mode and one joint target per waypoint");
  }
  const Limits& L = robot.limits();
  const int n = robot.num_joints();
  const int K = static_cast<int>(req.joint_targets.size());
  const Eigen::ArrayXd lo = L.position_min_rad.array() + o.position_margin_rad;
  const Eigen::ArrayXd hi = L.position_max_rad.array() - o.position_margin_rad;
  // Three control points from the start state, then the targets (inside the margin), the last
  // twice more: position, velocity and acceleration there are the last target's, 0 and 0.
  Eigen::MatrixXd C(K + 5, n);
  for (int k = 0; k < K; ++k)
    C.row(3 + k) = req.joint_targets[static_cast<size_t>(k)].array().max(lo).min(hi).transpose();
  C.row(K + 3) = C.row(K + 2);
  C.row(K + 4) = C.row(K + 2);
  const Eigen::Matrix3d R_ref = Eigen::Matrix3d::Identity();
  const std::optional<JointStart> start(
      JointStart{req.current.position, req.current.velocity, req.current.acceleration});

  SmoothingResult result;
  result.mode = SmoothingMode::kJoint;
  result.status = SmoothingStatus::kInfeasible;
  std::string reason = "no stretch up to max_time_scale";
  for (double scale : time_scales(o.max_time_scale)) {
    if (scale > o.max_time_scale + 1e-12) break;
    const double h = req.chunk.period_s * scale;
    C.topRows<3>() =
        CubicBSpline::start_control_points(req.current.position, req.current.velocity, req.current.acceleration, h);
    // The derivatives' control points are differences of C over h, h^2, h^3: bounding them bounds
    // velocity, acceleration and jerk everywhere (convex hull), not only at samples.
    const Eigen::MatrixXd d1 = (C.bottomRows(K + 4) - C.topRows(K + 4)) / h;
    const Eigen::MatrixXd d2 = (d1.bottomRows(K + 3) - d1.topRows(K + 3)) / h;
    const Eigen::MatrixXd d3 = (d2.bottomRows(K + 2) - d2.topRows(K + 2)) / h;
    const std::pair<const Eigen::MatrixXd*, const Eigen::VectorXd*> bounds[3] = {
        {&d1, &L.velocity_rad_s}, {&d2, &L.acceleration_rad_s2}, {&d3, &L.jerk_rad_s3}};
    const char* names[3] = {"velocity", "acceleration", "jerk"};
    bool within = true;
    for (int order = 0; order < 3 && within; ++order) {
      const Eigen::VectorXd peak = bounds[order].first->cwiseAbs().colwise().maxCoeff().transpose();
      for (int j = 0; j < n && within; ++j) {
        if (peak(j) <= (*bounds[order].second)(j)) continue;
        within = false;
        std::ostringstream why;
        why << names[order] << " of joint " << j + 1 << " reaches " << peak(j) << " against its limit "
            << (*bounds[order].second)(j) << " at time scale " << scale;
        reason = why.str();
      }
    }
    if (!within) continue;
    const CubicBSpline spline(C, h);
    std::vector<double> times_s;
    for (const Waypoint& w : req.chunk.waypoints) times_s.push_back(w.time_from_start_s * scale);
    Trajectory traj = sample_trajectory(spline, robot, true, R_ref, req, times_s);
    const ValidationResult check = validate_trajectory(traj, L, start);
    if (!check.valid) {
      reason = "the trajectory fails validation: " + check.message();
      if (check.violation->quantity == "cartesian_speed") continue;  // slower may do
      break;
    }
    const TrackingError err = tracking_error(spline, robot, true, R_ref, req.chunk, times_s);
    result.status = scale > 1.0 ? SmoothingStatus::kSlowedDown : SmoothingStatus::kSolved;
    result.trajectory = std::move(traj);
    result.spline = spline;
    result.time_scale = scale;
    result.max_position_error_m = err.position_m;
    result.max_rotation_error_rad = err.rotation_rad;
    reason.clear();
    break;
  }
  result.message = reason;
  result.solve_time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace cavla
