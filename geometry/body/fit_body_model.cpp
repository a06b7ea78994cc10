#include "geometry/body/fit_body_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// Central-difference step for every parameter (radians for theta, units of beta for beta).
// Both kinds have a natural scale of about 1, the surface is smooth (C-infinity) in them, and
// the truncation error h^2 |p'''| / 6 ~ 1e-13 and the rounding error eps |p| / h ~ 1e-10 (in
// the units of the vertices, |p| ~ 1 m) are both far below float32 rounding of a stored shape.
constexpr double kStep = 1e-6;

// LM damping bounds, relative to the largest diagonal entry of the Gauss-Newton matrix: the
// initial damping is kInitialDamping times it; a run whose damping has grown past kMaxDamping
// times it (steps rejected again and again: the objective is at its rounding floor) stops.
constexpr double kInitialDamping = 1e-3;
constexpr double kMaxDamping = 1e12;

// Balancing stops once fit_term and lambda * reg_term agree to this relative amount (|log q|).
constexpr double kBalanceTolerance = 1e-2;
// Slopes of log q over log lambda: assumed in the first round (a linear model with a
// reachable target has 1; curvatures spread around lambda flatten it: 0.2 to 0.5 measured on
// the built-in families), and the range a secant slope is clamped to.
constexpr double kFirstBalanceSlope = 0.5;
constexpr double kMinBalanceSlope = 0.15;
constexpr double kMaxBalanceSlope = 4.0;
// A regularization term at or below this times the parameter count (an rms change of 1e-6 per
// parameter, float32 rounding of the stored parameters) counts as zero: the fit stayed at init
// (the target is init's own shape to rounding), and the balance is undefined.
constexpr double kTinyRegTermPerParameter = 1e-12;
// Largest change of log lambda in one balancing round (a factor of 1e4).
constexpr double kMaxLogLambdaStep = 9.2;

Pose pose_of(const BodyModel& model, const Eigen::VectorXd& params) {
  const Index J = model.skeleton.num_joints();
  Pose pose = Pose::rest(J);
  for (Index j = 0; j < J; ++j) pose.rotations.row(j) = params.segment<3>(3 * j).transpose();
  return pose;
}

// pose_body_params for a model and params already checked: linear_blend_skinning without its
// per-call weight check, which costs twice the blending itself and would run 2 (3J + P) times
// per Jacobian (inside the Jacobian's parallel loop the blend's own loop runs serially).
MatrixX3d evaluate_checked(const BodyModel& model, const Eigen::VectorXd& params) {
  return linear_blend_skinning_unchecked(
      model.mesh.V, model.weights,
      body_transforms(model, pose_of(model, params), params.tail(model.num_shape_parameters())));
}

MatrixX3d translated(MatrixX3d V, const Eigen::Vector3d& t) {
  V.rowwise() += t.transpose();
  return V;
}

// One LM run at fixed lambda minimizes E(x, t) = ||p(x) + t - p0||^2 + lambda ||x - x_m||^2, or
// with an implicit target f, E(x, t) = sum_i f(p_i(x) + t)^2 + lambda ||x - x_m||^2.
struct Problem {
  const BodyModel& model;
  const MatrixX3d& target;           // p0 (the mesh fit; empty for an implicit one)
  const ImplicitFunction* implicit;  // f, or null for the mesh fit
  const Eigen::VectorXd& anchor;     // x_m
  double lambda;
  bool fit_translation;
  // relevant[k]: parameter k can move a vertex (joint rotations whose subtree has no skinning
  // weight, e.g. BVH End Sites, move none: their Jacobian column is exactly zero).
  std::vector<bool> relevant;
};

struct State {
  Eigen::VectorXd x;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  MatrixX3d vertices;  // p(x) + t
  // Implicit fit: f and its gradient at the vertices (the residual and its rows dr_i / dp_i).
  Eigen::VectorXd values;
  MatrixX3d gradients;
  double fit_term = 0;
  double reg_term = 0;
  double objective(double lambda) const { return fit_term + lambda * reg_term; }
};

State evaluate(const Problem& pb, const Eigen::VectorXd& x, const Eigen::Vector3d& t) {
  State s;
  s.x = x;
  s.t = t;
  s.vertices = translated(evaluate_checked(pb.model, x), t);
  if (pb.implicit) {
    (*pb.implicit)(s.vertices, s.values, s.gradients);
    const Eigen::Index n = s.vertices.rows();
    if (s.values.size() != n || s.gradients.rows() != n)
      throw InputError("fit_body_model_to_implicit: f returned " + std::to_string(s.values.size()) +
                       " values and " + std::to_string(s.gradients.rows()) + " gradients for " +
                       std::to_string(n) + " points");
    if (!s.values.allFinite() || !s.gradients.allFinite())
      throw InputError("fit_body_model_to_implicit: f returned a non-finite value or gradient");
    s.fit_term = s.values.squaredNorm();
  } else {
    s.fit_term = (s.vertices - pb.target).squaredNorm();
  }
  s.reg_term = (x - pb.anchor).squaredNorm();
  return s;
}

std::vector<bool> relevant_parameters(const BodyModel& model) {
  const Index J = model.skeleton.num_joints();
  std::vector<bool> weighted(J, false);
  const SkinningWeights& w = model.weights;
  for (Eigen::Index i = 0; i < w.joint.rows(); ++i) {
    for (int s = 0; s < 4; ++s) {
      if (w.weight(i, s) != 0.0) weighted[w.joint(i, s)] = true;
    }
  }
  // Children come after their parents: a reverse sweep collects the subtrees.
  for (Index j = J - 1; j > 0; --j) {
    if (weighted[j]) weighted[model.skeleton.joints[j].parent] = true;
  }
  std::vector<bool> relevant(num_body_params(model), true);
  for (Index j = 0; j < J; ++j) {
    for (int a = 0; a < 3; ++a) relevant[3 * j + a] = weighted[j];
  }
  return relevant;
}

// Jacobian of the stacked vertex coordinates (3n, vertex-major) with respect to x, by central
// differences, one parameter per OpenMP task (evaluation only reads the model).
Eigen::MatrixXd jacobian(const Problem& pb, const Eigen::VectorXd& x) {
  const Eigen::Index n = pb.model.mesh.V.rows();
  const Eigen::Index m = x.size();
  Eigen::MatrixXd Jm = Eigen::MatrixXd::Zero(3 * n, m);
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index k = 0; k < m; ++k) {
    if (!pb.relevant[static_cast<std::size_t>(k)]) continue;
    Eigen::VectorXd xp = x, xm = x;
    xp(k) += kStep;
    xm(k) -= kStep;
    const MatrixX3d d = (evaluate_checked(pb.model, xp) - evaluate_checked(pb.model, xm)) /
                        (xp(k) - xm(k));  // the steps actually taken, after rounding
    Jm.col(k) = Eigen::Map<const Eigen::VectorXd>(d.data(), 3 * n);
  }
  return Jm;
}

struct RunResult {
  State state;
  int iterations = 0;
};

// Levenberg-Marquardt on E at fixed lambda from x = anchor, t = 0. Unknowns z = (x, t); the
// translation columns of the Jacobian are analytic (identity per vertex) and unregularized.
// Normal equations of one step: (J^T J + lambda D + mu I) dz = -(J^T r + lambda D (x - x_m)),
// D = diag(1 for x, 0 for t). A step is accepted when it lowers E (then mu /= 10), otherwise
// rejected (mu *= 10). Stops when an accepted step lowers E by less than tolerance * E, when E
// is zero, when mu has grown past kMaxDamping times the largest diagonal entry, or after
// max_iterations steps (accepted or not).
RunResult levenberg_marquardt(const Problem& pb, const BodyFitOptions& options) {
  const Eigen::Index n = pb.model.mesh.V.rows();
  const Eigen::Index m = pb.anchor.size();
  const Eigen::Index dim = m + (pb.fit_translation ? 3 : 0);

  RunResult out;
  State cur = evaluate(pb, pb.anchor, Eigen::Vector3d::Zero());
  double E = cur.objective(pb.lambda);
  Eigen::MatrixXd H(dim, dim);
  Eigen::VectorXd g(dim);
  bool need_linearization = true;
  double mu = -1;
  double max_diag = 0;

  while (out.iterations < options.max_iterations && E > 0) {
    if (need_linearization) {
      Eigen::MatrixXd Jx = jacobian(pb, cur.x);
      // The residual and its Jacobian in x; d r / d t is, per residual row, the identity (mesh
      // fit: r = p(x) + t - p0, 3 rows per vertex) or the gradient of f (implicit fit:
      // r_i = f(p_i(x) + t), one row per vertex, chain rule through the vertex).
      Eigen::VectorXd r;
      Eigen::MatrixXd Jt;  // (rows, 3)
      if (pb.implicit) {
        Eigen::MatrixXd Jr(n, m);
        for (Eigen::Index i = 0; i < n; ++i)
          Jr.row(i) = cur.gradients.row(i) * Jx.middleRows(3 * i, 3);
        Jx = std::move(Jr);
        r = cur.values;
        Jt = cur.gradients;
      } else {
        const MatrixX3d R = cur.vertices - pb.target;  // residual r = p(x) + t - p0
        r = Eigen::Map<const Eigen::VectorXd>(R.data(), 3 * n);
        Jt = Eigen::MatrixXd::Zero(3 * n, 3);
        for (Eigen::Index i = 0; i < n; ++i) Jt.middleRows(3 * i, 3).setIdentity();
      }
      H.setZero();
      Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(m, m);
      JtJ.selfadjointView<Eigen::Lower>().rankUpdate(Jx.transpose());  // half the work of J^T J
      H.topLeftCorner(m, m) = JtJ.selfadjointView<Eigen::Lower>();
      H.topLeftCorner(m, m).diagonal().array() += pb.lambda;
      g.head(m).noalias() = Jx.transpose() * r;
      g.head(m) += pb.lambda * (cur.x - pb.anchor);
      if (pb.fit_translation) {
        H.block(m, 0, 3, m) = Jt.transpose() * Jx;
        H.block(0, m, m, 3) = H.block(m, 0, 3, m).transpose();
        H.block(m, m, 3, 3) = Jt.transpose() * Jt;
        g.tail(3) = Jt.transpose() * r;
      }
      max_diag = std::max(H.diagonal().maxCoeff(), std::numeric_limits<double>::min());
      if (mu < 0) mu = kInitialDamping * max_diag;
      need_linearization = false;
    }
    if (mu > kMaxDamping * max_diag) break;
    ++out.iterations;

    Eigen::MatrixXd A = H;
    A.diagonal().array() += mu;
    const Eigen::LLT<Eigen::MatrixXd> llt(A);
    if (llt.info() != Eigen::Success) {
      mu *= 10;
      continue;
    }
    const Eigen::VectorXd dz = -llt.solve(g);
    const Eigen::Vector3d dt =
        pb.fit_translation ? Eigen::Vector3d(dz.tail<3>()) : Eigen::Vector3d::Zero();
    const Eigen::VectorXd x_new = cur.x + dz.head(m);
    if (!x_new.allFinite() || !dt.allFinite()) {
      mu *= 10;
      continue;
    }
    State cand = evaluate(pb, x_new, cur.t + dt);
    const double E_new = cand.objective(pb.lambda);
    if (E_new < E) {
      const double decrease = E - E_new;
      cur = std::move(cand);
      const double E_old = E;
      E = E_new;
      mu = std::max(mu / 10, std::numeric_limits<double>::min());
      need_linearization = true;
      if (decrease < options.tolerance * E_old) break;
    } else {
      mu *= 10;
    }
  }
  out.state = std::move(cur);
  return out;
}

}  // namespace

Index num_body_params(const BodyModel& model) {
  return 3 * model.skeleton.num_joints() + model.num_shape_parameters();
}

MatrixX3d pose_body_params(const BodyModel& model, const Eigen::VectorXd& params) {
  const Index J = model.skeleton.num_joints();
  if (params.size() != num_body_params(model)) {
    throw InputError("pose_body_params: the parameter vector has " + std::to_string(params.size()) +
                     " entries, expected " + std::to_string(num_body_params(model)) + " (3 x " +
                     std::to_string(J) + " joint rotations + " +
                     std::to_string(model.num_shape_parameters()) + " shape parameters)");
  }
  return pose_body(model, pose_of(model, params), params.tail(model.num_shape_parameters()));
}

namespace {

BodyFit fit(const BodyModel& model, const MatrixX3d& target, const ImplicitFunction* implicit,
            const Eigen::VectorXd& init, const BodyFitOptions& options);

}  // namespace

BodyFit fit_body_model(const BodyModel& model, const MatrixX3d& target, const Eigen::VectorXd& init,
                       const BodyFitOptions& options) {
  model.check();
  if (target.rows() != model.mesh.V.rows()) {
    throw InputError("fit_body_model: target has " + std::to_string(target.rows()) +
                     " vertices (rows), the model has " + std::to_string(model.mesh.V.rows()));
  }
  if (!target.allFinite()) throw InputError("fit_body_model: target has NaN/Inf coordinates");
  return fit(model, target, nullptr, init, options);
}

BodyFit fit_body_model_to_implicit(const BodyModel& model, const ImplicitFunction& f,
                                   const Eigen::VectorXd& init, const BodyFitOptions& options) {
  model.check();
  if (!f) throw InputError("fit_body_model_to_implicit: no implicit function");
  const MatrixX3d none;
  return fit(model, none, &f, init, options);
}

namespace {

BodyFit fit(const BodyModel& model, const MatrixX3d& target, const ImplicitFunction* implicit,
            const Eigen::VectorXd& init, const BodyFitOptions& options) {
  if (init.size() != num_body_params(model)) {
    throw InputError(
        "fit_body_model: init has " + std::to_string(init.size()) +
        " entries, expected num_body_params = " + std::to_string(num_body_params(model)));
  }
  if (!init.allFinite()) throw InputError("fit_body_model: init has NaN/Inf entries");
  if (options.max_iterations < 1) {
    throw InputError("fit_body_model: max_iterations is " + std::to_string(options.max_iterations) +
                     ", expected >= 1");
  }
  if (options.balance_rounds < 0) {
    throw InputError("fit_body_model: balance_rounds is " + std::to_string(options.balance_rounds) +
                     ", expected >= 0");
  }
  if (!std::isfinite(options.lambda)) {
    throw InputError("fit_body_model: lambda is not finite, expected >= 0 or < 0 (balanced)");
  }
  if (!std::isfinite(options.tolerance) || options.tolerance < 0) {
    throw InputError("fit_body_model: tolerance is " + std::to_string(options.tolerance) +
                     ", expected a finite value >= 0");
  }

  const bool balanced = options.lambda < 0;
  Problem pb{model,
             target,
             implicit,
             init,
             balanced ? 1.0 : options.lambda,
             options.fit_translation,
             relevant_parameters(model)};
  RunResult run = levenberg_marquardt(pb, options);
  int iterations = run.iterations;

  if (balanced) {
    // Solve log q(lambda) = 0, q = fit_term / (lambda reg_term), over u = log lambda. For a
    // target the body can reach, q grows with lambda (a stiffer regularizer fits less and
    // moves less), though slowly and not always monotonically (each lambda's fit is a separate
    // nonlinear solve). Secant steps (the first with slope kFirstBalanceSlope), by false
    // position inside the bracket once one is known. Every round refits from init, and the
    // best balanced round is reported: with a large residual no body explains, q has a
    // minimum above 1 and no lambda balances.
    struct Round {
      double u, v;  // log lambda, log q
    };
    std::vector<Round> rounds;
    const double tiny_reg = kTinyRegTermPerParameter * static_cast<double>(init.size());
    const auto log_q = [](const State& st, double lambda) {
      return std::log(std::max(st.fit_term, std::numeric_limits<double>::min())) -
             std::log(lambda) - std::log(st.reg_term);
    };
    // |log q|, infinite when reg_term counts as zero (no balance to strike).
    const auto imbalance = [&](const State& st, double lambda) {
      return st.reg_term <= tiny_reg ? HUGE_VAL : std::abs(log_q(st, lambda));
    };
    RunResult best = run;
    double best_lambda = pb.lambda;
    for (int round = 0; round < options.balance_rounds; ++round) {
      if (imbalance(run.state, pb.lambda) < imbalance(best.state, best_lambda)) {
        best = run;
        best_lambda = pb.lambda;
      }
      // reg_term ~ 0: the fit stayed at init (the target is init's own shape), keep lambda.
      if (run.state.reg_term <= tiny_reg) break;
      const Round cur{std::log(pb.lambda), log_q(run.state, pb.lambda)};
      if (std::abs(cur.v) < kBalanceTolerance) break;
      rounds.push_back(cur);

      // A falling q is trusted only above 1 on both rounds: there a residual no body explains
      // dominates (q has a minimum, possibly above 1, and more lambda brings q down). Below 1 a
      // falling q is noise of the separate nonlinear fits, and more lambda is the way up.
      double slope = kFirstBalanceSlope;
      if (rounds.size() >= 2) {
        const Round& prev = rounds[rounds.size() - 2];
        const double s = (cur.v - prev.v) / (cur.u - prev.u);
        if (std::isfinite(s) && s > 0) {
          slope = std::clamp(s, kMinBalanceSlope, kMaxBalanceSlope);
        } else if (std::isfinite(s) && s < 0 && cur.v > 0 && prev.v > 0) {
          slope = std::clamp(s, -kMaxBalanceSlope, -kMinBalanceSlope);
        }
      }
      double u = cur.u - std::clamp(cur.v / slope, -kMaxLogLambdaStep, kMaxLogLambdaStep);
      // Bracket: the largest u seen with q < 1 and the smallest with q > 1.
      double lo = -HUGE_VAL, hi = HUGE_VAL, v_lo = 0, v_hi = 0;
      for (const Round& r : rounds) {
        if (r.v < 0 && r.u > lo) {
          lo = r.u;
          v_lo = r.v;
        }
        if (r.v > 0 && r.u < hi) {
          hi = r.u;
          v_hi = r.v;
        }
      }
      if (std::isfinite(lo) && std::isfinite(hi) && lo < hi) {
        // False position, kept a tenth of the bracket away from its ends so it keeps shrinking.
        const double w = hi - lo;
        u = std::clamp(lo - v_lo * w / (v_hi - v_lo), lo + 0.1 * w, hi - 0.1 * w);
      }
      pb.lambda = std::exp(u);
      run = levenberg_marquardt(pb, options);
      iterations += run.iterations;
    }
    if (imbalance(best.state, best_lambda) < imbalance(run.state, pb.lambda)) {
      run = std::move(best);
      pb.lambda = best_lambda;
    }
  }

  BodyFit fit;
  fit.params = run.state.x;
  fit.translation = run.state.t;
  fit.vertices = std::move(run.state.vertices);
  fit.fit_term = run.state.fit_term;
  fit.reg_term = run.state.reg_term;
  fit.lambda = pb.lambda;
  fit.iterations = iterations;
  return fit;
}

}  // namespace
}  // namespace arapd::geometry
