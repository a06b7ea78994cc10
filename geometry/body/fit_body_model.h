#pragma once
// Fitting the family's parametric body model to a shape of its connectivity (paper appendix
// "Parametric Fitting of SMPL and SMAL Models", "Mesh Fitting"): metric e_t is the Hausdorff
// distance between a generated shape and this fit. With p(theta, beta) = pose_body(model, ...)
// and (theta_m, beta_m) the parameters of the closest training shape,
//     min_{theta, beta} ||p0 - p(theta, beta)||^2 + lambda (||theta - theta_m||^2 + ||beta -
//     beta_m||^2)
// by Gauss-Newton (Levenberg-Marquardt damped) from (theta_m, beta_m), optionally with an
// unregularized global translation added to p (BodyFitOptions::fit_translation). The Jacobian is
// taken by central differences of pose_body_params (step 1e-6 in radians and in units of beta,
// both of natural scale 1), in parallel over parameters. The paper sets lambda "so
// that the fitting term and the regularization term have the same values"; see
// BodyFitOptions::lambda for how that is done here.
//
// Parameter vectors use the params.npy layout of geometry/body/body_family.h: the J joints'
// axis-angle rotations (joint-major, 3 each), then the model's shape parameters beta.

#include <functional>

#include "geometry/body/body_model.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

// Number of entries of a parameter vector of `model`: 3 J + P.
Index num_body_params(const BodyModel& model);

// The posed and shaped surface (#V by 3) of a params.npy-layout vector. Throws InputError when
// its length is not num_body_params(model).
MatrixX3d pose_body_params(const BodyModel& model, const Eigen::VectorXd& params);

struct BodyFitOptions {
  int max_iterations = 30;  // Levenberg-Marquardt steps (accepted or not) per lambda (>= 1)
  // Weight of the regularizer, squared vertex units per squared parameter unit (m^2 / rad^2 for
  // the built-in families). lambda >= 0: used as given, one LM run (0: unregularized, the LM
  // damping alone keeps directions that move no vertex still). lambda < 0 (default): the
  // paper's balance, fit_term = lambda * reg_term at the solution, i.e. q(lambda) =
  // fit_term / (lambda reg_term) = 1. The first fit uses lambda = 1; each of up to
  // `balance_rounds` further rounds refits from init with a new lambda: a secant step on
  // log q over log lambda (slope 1/2 in the first round, then the last two rounds' slope,
  // clamped to 0.15..4 in magnitude and negative only while q > 1 on both; at most a factor
  // 1e4 per round), replaced by false position once
  // rounds on both sides of q = 1 are known. Rounds stop once q is within 1% of 1, or when
  // reg_term is zero (below 1e-12 per parameter: the fit stayed at init, the target is init's
  // own shape to rounding), which keeps lambda. The round with q closest to 1 is returned
  // (when a residual no body explains dominates, q has a minimum above 1 and no lambda
  // balances: then the rounds walk towards that minimum, and the closest is returned);
  // since every round restarts from init, a fit with that lambda given explicitly returns the
  // same result. (The literal update lambda <- fit_term / reg_term = q lambda does not
  // converge: in log lambda its slope at the balance is 1 + that of log q, above 1 (2 for a
  // linear model), so it moves away.)
  double lambda = -1.0;
  int balance_rounds = 6;  // refits after the first fit when balancing (>= 0)
  // Stop a run when an accepted step lowers the objective by less than this fraction of it.
  double tolerance = 1e-10;
  // Also fit a global translation t (unregularized, 3 unknowns), so the fit measures deformation,
  // not placement: the built-in families store shapes with root translation zero, generated
  // shapes need not be. false: t = 0.
  bool fit_translation = true;
};

struct BodyFit {
  Eigen::VectorXd params;                                 // fitted parameters (params.npy layout)
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // fitted global translation t
  MatrixX3d vertices;   // pose_body_params(model, params) + translation, #V by 3
  double fit_term = 0;  // ||p0 - vertices||^2 at the solution (squared vertex units)
  double reg_term = 0;  // ||params - init||^2 at the solution (translation not included)
  double lambda = 0;    // the lambda of the reported fit
  int iterations = 0;   // LM steps over all rounds
};

// Fits `model` to `target` (#V by 3, the model's connectivity and units) from `init` (the
// closest training shape's parameters, which are also the regularizer's anchor). Throws
// InputError naming the mismatch when target's vertex count or init's length is wrong, when
// target or init has non-finite entries, or when an option is out of range. Thread-safe (reads
// model only); uses OpenMP threads for the Jacobian.
BodyFit fit_body_model(const BodyModel& model, const MatrixX3d& target, const Eigen::VectorXd& init,
                       const BodyFitOptions& options = {});

// An implicit surface {x : f(x) = 0}: values (n) and gradients (n by 3) of f at points (n by 3).
using ImplicitFunction =
    std::function<void(const MatrixX3d& points, Eigen::VectorXd& values, MatrixX3d& gradients)>;

// The paper's appendix "Implicit Surface Fitting": the same fit with the fitting term
// sum_i f(p_i(theta, beta) + t)^2 (the residual of each vertex is f there; its Jacobian, the
// gradient of f times the vertex's), from init, with the same options (lambda in squared units
// of f per squared parameter unit). BodyFit::fit_term is that sum. f is called from the calling
// thread only. Throws InputError as fit_body_model, and when f is empty or returns the wrong
// sizes or non-finite values.
BodyFit fit_body_model_to_implicit(const BodyModel& model, const ImplicitFunction& f,
                                   const Eigen::VectorXd& init, const BodyFitOptions& options = {});

}  // namespace arapd::geometry
