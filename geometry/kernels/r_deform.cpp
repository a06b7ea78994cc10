#include "geometry/kernels/r_deform.h"

#include <algorithm>
#include <string>

#include "geometry/core/error.h"
#include "geometry/kernels/percentile.h"

namespace arapd::geometry {

std::vector<float> r_deform(const ShapeStackView& shapes, const ShapeStackView& reference,
                            const std::vector<std::vector<Index>>& closest,
                            const Adjacency& adjacency, const RDeformOptions& options) {
  return r_deform(
      shapes, reference, closest, adjacency, options,
      [](const ShapeStackView& P, const ShapeStackView& Q, const std::vector<Index>& pairs,
         const Adjacency& adj, const FitRotationsOptions& fit,
         float* residuals) { fit_rotations(P, Q, pairs, adj, fit, nullptr, residuals); },
      [](const float* values, std::int64_t rows, std::int64_t cols, double p, float* out) {
        percentile(values, rows, cols, p, out);
      });
}

std::vector<float> r_deform(const ShapeStackView& shapes, const ShapeStackView& reference,
                            const std::vector<std::vector<Index>>& closest,
                            const Adjacency& adjacency, const RDeformOptions& options,
                            const FitResidualsFn& fit_residuals, const PercentileFn& pct_rows) {
  if (options.top_k < 1) {
    throw InputError("r_deform: top_k = " + std::to_string(options.top_k) + ", expected >= 1");
  }
  if (!(options.p_c >= 0 && options.p_c <= 100)) {
    throw InputError("r_deform: p_c = " + std::to_string(options.p_c) + ", expected [0, 100]");
  }
  if (static_cast<std::int64_t>(closest.size()) != shapes.num_shapes) {
    throw InputError("r_deform: closest has " + std::to_string(closest.size()) +
                     " lists, expected one per shape (" + std::to_string(shapes.num_shapes) + ")");
  }
  for (std::size_t b = 0; b < closest.size(); ++b) {
    if (static_cast<int>(closest[b].size()) < options.top_k) {
      throw InputError("r_deform: closest[" + std::to_string(b) + "] has " +
                       std::to_string(closest[b].size()) +
                       " entries, expected >= top_k = " + std::to_string(options.top_k));
    }
  }
  const std::int64_t S = shapes.num_shapes, n = shapes.num_points;
  std::vector<float> score(S, 0.f);
  if (S == 0) return score;
  if (n == 0) throw InputError("r_deform: shapes have no points");
  FitRotationsOptions fit;
  fit.mode = options.mode;
  // Chunks of shapes bound the residual buffer (chunk * n floats) whatever S is.
  const std::int64_t chunk = std::max<std::int64_t>(1, (std::int64_t{1} << 24) / n);
  std::vector<float> residuals, pct;
  std::vector<Index> pairs;
  for (std::int64_t s0 = 0; s0 < S; s0 += chunk) {
    const std::int64_t m = std::min(chunk, S - s0);
    const ShapeStackView part{shapes.shape(s0), m, n};
    residuals.resize(m * n);
    pct.resize(m);
    for (int k = 0; k < options.top_k; ++k) {
      pairs.resize(m);
      for (std::int64_t b = 0; b < m; ++b) pairs[b] = closest[s0 + b][k];
      // r_i of eq. Eq:Deformation:i for every vertex, then the p_c-th percentile per shape.
      fit_residuals(part, reference, pairs, adjacency, fit, residuals.data());
      pct_rows(residuals.data(), m, n, options.p_c, pct.data());
      for (std::int64_t b = 0; b < m; ++b) score[s0 + b] += pct[b];
    }
  }
  for (auto& x : score) x /= static_cast<float>(options.top_k);
  return score;
}

}  // namespace arapd::geometry
