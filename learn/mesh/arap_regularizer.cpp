#include "learn/mesh/arap_regularizer.h"

#include <algorithm>

namespace arapd::learn {

torch::Tensor directed_edges(const geometry::Adjacency& adj, const torch::Device& device) {
  std::vector<std::int64_t> from, to;
  from.reserve(adj.neighbors.size());
  to.reserve(adj.neighbors.size());
  for (geometry::Index i = 0; i < adj.num_vertices(); ++i)
    for (const geometry::Index* j = adj.begin(i); j != adj.end(i); ++j) {
      from.push_back(i);
      to.push_back(*j);
    }
  const auto count = static_cast<std::int64_t>(from.size());
  return torch::stack({torch::tensor(from, torch::kLong).view({count}),
                       torch::tensor(to, torch::kLong).view({count})})
      .to(device);
}

torch::Tensor arap_latent_hessian(const torch::Tensor& p, const torch::Tensor& J,
                                  const torch::Tensor& edges) {
  const auto n = p.size(0);
  TORCH_CHECK(p.dim() == 2 && p.size(1) == 3, "arap regularizer: p must be (n, 3), got ",
              p.sizes());
  TORCH_CHECK(J.dim() == 2 && J.size(0) == 3 * n, "arap regularizer: J must be (3n, d) = (", 3 * n,
              ", d), got ", J.sizes());
  const auto d = J.size(1);
  const torch::Tensor P = p.to(torch::kDouble);
  const torch::Tensor Jv = J.to(torch::kDouble).view({n, 3, d});
  const torch::Tensor from = edges[0], to = edges[1];
  const torch::Tensor e = P.index_select(0, from) - P.index_select(0, to);        // (E, 3)
  const torch::Tensor delta = Jv.index_select(0, from) - Jv.index_select(0, to);  // (E, 3, d)
  // sum over directed edges of delta(k) . delta(l): the 2 (L (x) I3) part of Hbar.
  const torch::Tensor flat = delta.reshape({-1, d});
  const torch::Tensor stretch = flat.t().matmul(flat);
  // b_i(k) = sum_j e_ij x delta_ij(k), scattered to the ring's centre i.
  const torch::Tensor cross = torch::cross(e.unsqueeze(2).expand_as(delta), delta, 1);
  const torch::Tensor b = torch::zeros({n, 3, d}, cross.options()).index_add(0, from, cross);
  // C_i = sum_j (|e|^2 I - e e^T), its pseudo-inverse (singular for collinear or empty rings).
  const torch::Tensor eye = torch::eye(3, P.options());
  const torch::Tensor outer =
      e.square().sum(1).view({-1, 1, 1}) * eye - e.unsqueeze(2) * e.unsqueeze(1);  // (E, 3, 3)
  const torch::Tensor C = torch::zeros({n, 3, 3}, outer.options()).index_add(0, from, outer);
  const torch::Tensor C_pinv = torch::linalg::pinv(C, 1e-12, /*hermitian=*/true);
  const torch::Tensor Cb = C_pinv.matmul(b);  // (n, 3, d)
  const torch::Tensor rotational = b.reshape({-1, d}).t().matmul(Cb.reshape({-1, d}));
  const torch::Tensor H = stretch - rotational;
  return 0.5 * (H + H.t());
}

torch::Tensor normalized_arap_regularizer(const torch::Tensor& p, const torch::Tensor& J,
                                          const torch::Tensor& edges, double delta) {
  const torch::Tensor H = arap_latent_hessian(p, J, edges);
  const torch::Tensor Jd = J.to(torch::kDouble);
  const auto d = Jd.size(1);
  const torch::Tensor E = Jd.t().matmul(Jd) + delta * torch::eye(d, Jd.options());
  // trace(E^-1 H) through a Cholesky solve (E is symmetric positive definite).
  const torch::Tensor L = torch::linalg::cholesky(E);
  return torch::cholesky_solve(H, L).trace();
}

torch::Tensor arapreg_regularizer(const torch::Tensor& p, const torch::Tensor& J,
                                  const torch::Tensor& edges) {
  const torch::Tensor lambda = torch::linalg::eigvalsh(arap_latent_hessian(p, J, edges), "L");
  const double floor = std::max(lambda.detach().max().item<double>(), 1e-300) * 1e-12;
  return lambda.clamp_min(floor).sqrt().sum();
}

std::pair<torch::Tensor, torch::Tensor> decoder_jacobian(
    const std::function<torch::Tensor(const torch::Tensor&)>& decode, const torch::Tensor& z,
    const torch::Tensor& directions, double h) {
  TORCH_CHECK(z.dim() == 1, "decoder jacobian: z must be (d), got ", z.sizes());
  TORCH_CHECK(directions.dim() == 2 && directions.size(0) == z.size(0),
              "decoder jacobian: directions must be (d, k) = (", z.size(0), ", k), got ",
              directions.sizes());
  TORCH_CHECK(h > 0, "decoder jacobian: step h must be > 0");
  const torch::Tensor codes =
      torch::cat({z.unsqueeze(0), z.unsqueeze(0) + h * directions.t().to(z.dtype())});
  const torch::Tensor shapes = decode(codes);  // (k + 1, n, 3)
  const torch::Tensor p = shapes[0];
  const torch::Tensor J = ((shapes.narrow(0, 1, directions.size(1)) - p) / h)
                              .reshape({directions.size(1), -1})
                              .t();  // (3n, k), vertex-major rows
  return {p, J};
}

}  // namespace arapd::learn
