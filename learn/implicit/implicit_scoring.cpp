#include "learn/implicit/implicit_scoring.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "geometry/kernels/level_set_displacement.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/r_deform.h"
#include "learn/implicit/implicit_regularizer.h"

namespace arapd::learn {
namespace {

torch::Tensor points_tensor(const geometry::MatrixX3d& V, const torch::Tensor& like) {
  return torch::from_blob(const_cast<double*>(V.data()), {V.rows(), 3}, torch::kDouble)
      .clone()
      .to(like.device(), like.scalar_type());
}

geometry::MatrixX3d to_points(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kDouble).contiguous();
  geometry::MatrixX3d V(c.size(0), 3);
  std::copy_n(c.data_ptr<double>(), V.size(), V.data());
  return V;
}

Eigen::MatrixXd to_matrix(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kDouble).contiguous();
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(c.size(0), c.size(1));
  std::copy_n(c.data_ptr<double>(), m.size(), m.data());
  return m;
}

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
    const SurfaceDerivatives s = surface_derivatives(decoder, points_tensor(V, like), z, false);
    const geometry::LevelSetDisplacement solver(V, adj, to_points(s.dx));
    if (!solver.ok()) {
      result.problem = "step " + std::to_string(t + 1) + " of " + std::to_string(steps) + ": " +
                       solver.problem();
      return result;
    }
    const Eigen::MatrixXd f = -(to_matrix(s.dz) * to_matrix(step.unsqueeze(1)));  // n x 1
    const Eigen::MatrixXd d = solver.displacements(f).d;
    V += Eigen::Map<const geometry::MatrixX3d>(d.data(), n, 3);
    // One Newton step onto g(., z_{t+1}) = 0 along the gradient.
    const SurfaceDerivatives p =
        surface_derivatives(decoder, points_tensor(V, like), z + step, false);
    const geometry::MatrixX3d a = to_points(p.dx);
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

double gated_implicit_score(gpu::Backend& backend, ImplicitDecoder& decoder,
                            const ImplicitMesh& source, const torch::Tensor& source_code,
                            const ImplicitMesh& target, const torch::Tensor& target_code,
                            const geometry::RDeformOptions& options, int steps,
                            std::string* problem) {
  const double gated = std::numeric_limits<double>::infinity();
  const auto fail = [&](const std::string& why) {
    if (problem) *problem = why;
    return gated;
  };
  if (problem) problem->clear();
  if (!target.is_sphere_like()) return gated;  // the genus gate: not a problem, a verdict
  if (source.empty) return fail("the closest training code's mesh is empty");
  const CarriedMesh carried = carry_mesh(decoder, source.mesh, source_code, target_code, steps);
  if (!carried.ok()) return fail(carried.problem);
  return implicit_deformation_score(backend, source.mesh, carried.mesh, target.mesh, options);
}

}  // namespace arapd::learn
