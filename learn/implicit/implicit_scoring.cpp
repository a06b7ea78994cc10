#include "learn/implicit/implicit_scoring.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "geometry/kernels/level_set_displacement.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/r_deform.h"
#include "learn/common/tensor_convert.h"
#include "learn/implicit/implicit_regularizer.h"

namespace arapd::learn {
namespace {

std::vector<float> as_floats(const geometry::MatrixX3d& V) {
  std::vector<float> f(static_cast<std::size_t>(V.size()));
  for (Eigen::Index i = 0; i < V.size(); ++i) f[std::size_t(i)] = static_cast<float>(V.data()[i]);
  return f;
}

}  // namespace

CarriedMesh carry_mesh(ImplicitDecoder& decoder, const geometry::TriMesh& source,
                       const torch::Tensor& from, const torch::Tensor& to, int steps) {
  if (steps < 1) throw std::invalid_argument("carry_mesh: steps must be >= 1");
  CarriedMesh result;
  result.mesh = source;
  const auto n = static_cast<geometry::Index>(source.V.rows());
  if (n == 0 || source.F.rows() == 0) {
    result.problem = "the source mesh is empty";
    return result;
  }
  const geometry::Adjacency adj = geometry::adjacency(source.F, n);
  const torch::Tensor start = from.detach().to(torch::kCPU, torch::kDouble).reshape({-1});
  const torch::Tensor step =
      (to.detach().to(torch::kCPU, torch::kDouble).reshape({-1}) - start) / double(steps);
  geometry::MatrixX3d& V = result.mesh.V;
  const torch::Tensor like = decoder->parameters().front();
  for (int t = 0; t < steps; ++t) {
    const torch::Tensor z = start + double(t) * step;
    const SurfaceDerivatives s =
        surface_derivatives(decoder, matrix_to_tensor_like(V, like), z, false);
    const geometry::LevelSetDisplacement solver(V, adj, to_eigen(s.dx));
    if (!solver.ok()) {
      result.problem = "step " + std::to_string(t + 1) + " of " + std::to_string(steps) + ": " +
                       solver.problem();
      return result;
    }
    const Eigen::MatrixXd f = -(to_eigen(s.dz) * to_eigen(step.unsqueeze(1)));  // n x 1
    const Eigen::MatrixXd d = solver.displacements(f).d;
    V += Eigen::Map<const geometry::MatrixX3d>(d.data(), n, 3);
    // One Newton step onto g(., z_{t+1}) = 0 along the gradient.
    const SurfaceDerivatives p =
        surface_derivatives(decoder, matrix_to_tensor_like(V, like), z + step, false);
    const geometry::MatrixX3d a = to_eigen(p.dx);
    const torch::Tensor g = p.value.detach().to(torch::kCPU, torch::kDouble).contiguous();
    const double* gv = g.data_ptr<double>();
    for (geometry::Index i = 0; i < n; ++i) {
      const double norm2 = a.row(i).squaredNorm();
      if (norm2 > 0) V.row(i) -= (gv[i] / norm2) * a.row(i);
    }
    if (!V.allFinite()) {
      result.problem = "step " + std::to_string(t + 1) + ": the vertices are no longer finite";
      return result;
    }
  }
  return result;
}

double implicit_deformation_score(gpu::Backend& backend, const geometry::TriMesh& source,
                                  const geometry::TriMesh& carried, const geometry::TriMesh& target,
                                  const geometry::RDeformOptions& options) {
  const auto n = static_cast<geometry::Index>(source.V.rows());
  if (carried.V.rows() != n || target.V.rows() == 0)
    throw std::invalid_argument(
        "implicit_deformation_score: the carried mesh must have the source's vertices and the "
        "target some");
  const std::vector<float> p = as_floats(carried.V), q = as_floats(source.V),
                           t = as_floats(target.V);
  geometry::RDeformOptions one = options;
  one.top_k = 1;
  const std::vector<float> residual = gpu::r_deform(backend, {p.data(), 1, n}, {q.data(), 1, n},
                                                    {{0}}, geometry::adjacency(source.F, n), one);
  const std::vector<geometry::ChamferHausdorff> distance = backend.chamfer_hausdorff(
      {p.data(), 1, n}, {t.data(), 1, static_cast<std::int64_t>(target.V.rows())}, {{0, 0}});
  return double(residual[0]) + distance[0].hausdorff;
}

std::vector<double> gated_implicit_scores(
    gpu::Backend& backend, ImplicitDecoder& decoder, const ImplicitMesh& source,
    const torch::Tensor& source_code, const ImplicitMesh& target, const torch::Tensor& target_code,
    const geometry::RDeformOptions& options, const std::vector<double>& p_cs, int steps,
    std::string* problem) {
  std::vector<double> scores(p_cs.size(), std::numeric_limits<double>::infinity());
  if (problem) problem->clear();
  if (!target.is_sphere_like()) return scores;  // the genus gate: not a problem, a verdict
  if (source.empty) {
    if (problem) *problem = "the closest training code's mesh is empty";
    return scores;
  }
  const CarriedMesh carried = carry_mesh(decoder, source.mesh, source_code, target_code, steps);
  if (!carried.ok()) {
    if (problem) *problem = carried.problem;
    return scores;
  }
  geometry::RDeformOptions r = options;
  for (std::size_t k = 0; k < p_cs.size(); ++k) {
    r.p_c = p_cs[k];
    scores[k] = implicit_deformation_score(backend, source.mesh, carried.mesh, target.mesh, r);
  }
  return scores;
}

double gated_implicit_score(gpu::Backend& backend, ImplicitDecoder& decoder,
                            const ImplicitMesh& source, const torch::Tensor& source_code,
                            const ImplicitMesh& target, const torch::Tensor& target_code,
                            const geometry::RDeformOptions& options, int steps,
                            std::string* problem) {
  return gated_implicit_scores(backend, decoder, source, source_code, target, target_code, options,
                               {options.p_c}, steps, problem)[0];
}

}  // namespace arapd::learn
