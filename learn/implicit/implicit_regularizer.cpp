#include "learn/implicit/implicit_regularizer.h"

#include <algorithm>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "geometry/kernels/level_set_displacement.h"
#include "geometry/mesh/adjacency.h"
#include "learn/common/tensor_convert.h"

namespace arapd::learn {

SurfaceDerivatives surface_derivatives(ImplicitDecoder& decoder, const torch::Tensor& x,
                                       const torch::Tensor& z, bool create_graph) {
  TORCH_CHECK(x.dim() == 2 && x.size(1) == 3, "surface_derivatives: x must be (n, 3), got ",
              x.sizes());
  TORCH_CHECK(z.dim() == 1 && z.size(0) == decoder->options().latent_dim,
              "surface_derivatives: z must be (", decoder->options().latent_dim, "), got ",
              z.sizes());
  torch::AutoGradMode grad_mode(true);  // derivatives are taken even under a caller's NoGrad
  const torch::Tensor weight = decoder->parameters().front();
  const auto options = weight.options().requires_grad(false);
  const std::int64_t n = x.size(0);
  // One query point per batch row, so dg/dz comes per point.
  const torch::Tensor xs = x.detach().to(options).view({n, 1, 3}).requires_grad_(true);
  const torch::Tensor zs =
      z.detach().to(options).unsqueeze(0).expand({n, -1}).clone().requires_grad_(true);
  const torch::Tensor g = decoder->forward(xs, zs).view({n});
  const auto grads = torch::autograd::grad({g.sum()}, {xs, zs}, {}, /*retain_graph=*/create_graph,
                                           /*create_graph=*/create_graph);
  return {create_graph ? g : g.detach(), grads[0].view({n, 3}), grads[1]};
}

ImplicitRegularizer implicit_regularizer(ImplicitDecoder& decoder, const geometry::TriMesh& mesh,
                                         const torch::Tensor& z, const torch::Tensor& directions,
                                         double delta_relative, double backward_weight,
                                         ImplicitRegularizerForm form) {
  TORCH_CHECK(directions.dim() == 2 && directions.size(0) == decoder->options().latent_dim,
              "implicit_regularizer: directions must be (d, k) = (", decoder->options().latent_dim,
              ", k), got ", directions.sizes());
  ImplicitRegularizer result;
  const auto n = static_cast<geometry::Index>(mesh.V.rows());
  if (n == 0 || mesh.F.rows() == 0) {
    result.problem = "the code's mesh is empty";
    return result;
  }
  const bool backward = backward_weight != 0.0;
  const torch::Tensor weight = decoder->parameters().front();
  const torch::Tensor points = matrix_to_tensor_like(mesh.V, weight);
  const SurfaceDerivatives s = surface_derivatives(decoder, points, z, backward);
  const geometry::MatrixX3d a = to_eigen(s.dx);
  const Eigen::MatrixXd b = to_eigen(s.dz);        // n x d
  const Eigen::MatrixXd V = to_eigen(directions);  // d x k
  const geometry::LevelSetDisplacement solver(mesh.V, geometry::adjacency(mesh.F, n), a);
  if (!solver.ok()) {
    result.problem = solver.problem();
    return result;
  }
  // f_i = -b_i . v for every direction (eq. Eq:Imp:Linear:Cons).
  const geometry::LevelSetDisplacement::Solution primal = solver.displacements(-(b * V));
  const Eigen::MatrixXd& J = primal.d;
  const auto k = J.cols();
  const Eigen::MatrixXd HJ = solver.hessian() * J;
  const Eigen::MatrixXd M = J.transpose() * HJ;  // the pull-back metric J^T Hbar J
  result.jacobian = J;
  Eigen::MatrixXd dJ;  // dl/dJ
  if (form == ImplicitRegularizerForm::kNormalized) {
    // l = trace(E^-1 M), E = J^T J + delta I, in closed form with its gradient
    // dl/dJ = 2 Hbar J E^-1 - 2 J E^-1 M E^-1 (M and E symmetric).
    const double delta = delta_relative * std::max(J.squaredNorm() / double(k), 1e-30);
    const Eigen::LDLT<Eigen::MatrixXd> E(J.transpose() * J +
                                         delta * Eigen::MatrixXd::Identity(k, k));
    const Eigen::MatrixXd EinvM = E.solve(M);
    result.value = EinvM.trace();
    if (backward) {
      const Eigen::MatrixXd Einv = E.solve(Eigen::MatrixXd::Identity(k, k));
      dJ = 2.0 * HJ * Einv - 2.0 * J * (EinvM * Einv);
      // delta = delta_relative |J|^2 / k moves with J too: dl/ddelta = -trace(E^-1 E^-1 M).
      if (J.squaredNorm() / double(k) > 1e-30)
        dJ -= (Einv * EinvM).trace() * (2.0 * delta_relative / double(k)) * J;
    }
  } else {
    // ARAPReg's form (as arapreg_regularizer): l = sum_i sqrt(max(lambda_i(M), floor)), floor
    // 1e-12 of the largest; dl/dM = U diag(1 / (2 sqrt(lambda_i))) U^T over the unclamped
    // eigenvalues, dl/dJ = 2 Hbar J dl/dM.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (M + M.transpose()));
    const Eigen::VectorXd& lambda = eig.eigenvalues();
    const double floor = std::max(lambda.maxCoeff(), 1e-300) * 1e-12;
    Eigen::VectorXd slope(k);
    result.value = 0.0;
    for (Eigen::Index i = 0; i < k; ++i) {
      result.value += std::sqrt(std::max(lambda(i), floor));
      slope(i) = lambda(i) > floor ? 0.5 / std::sqrt(lambda(i)) : 0.0;
    }
    if (backward)
      dJ = 2.0 * HJ * (eig.eigenvectors() * slope.asDiagonal() * eig.eigenvectors().transpose());
  }
  result.ok = std::isfinite(result.value);
  if (!result.ok) {
    result.problem = "l_reg is not finite (a rank-deficient J?)";
    return result;
  }
  if (!backward) return result;

  const geometry::LevelSetDisplacement::Solution adjoint = solver.solve(dJ, {});
  Eigen::MatrixXd da(n, 3);
  for (geometry::Index i = 0; i < n; ++i)
    da.row(i) = -(adjoint.d.middleRows(3 * i, 3) * primal.lambda.row(i).transpose() +
                  J.middleRows(3 * i, 3) * adjoint.lambda.row(i).transpose())
                     .transpose();
  const Eigen::MatrixXd db = -(adjoint.lambda * V.transpose());  // n x d
  const torch::Tensor surrogate = (matrix_to_tensor_like(da, s.dx) * s.dx).sum() +
                                  (matrix_to_tensor_like(db, s.dz) * s.dz).sum();
  (backward_weight * surrogate).backward();
  return result;
}

}  // namespace arapd::learn
