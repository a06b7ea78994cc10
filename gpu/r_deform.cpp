#include "gpu/r_deform.h"

namespace arapd::gpu {

std::vector<float> r_deform(Backend& backend, const geometry::ShapeStackView& shapes,
                            const geometry::ShapeStackView& reference,
                            const std::vector<std::vector<geometry::Index>>& closest,
                            const geometry::Adjacency& adjacency,
                            const geometry::RDeformOptions& options) {
  return geometry::r_deform(
      shapes, reference, closest, adjacency, options,
      [&backend](const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                 const std::vector<geometry::Index>& pairs, const geometry::Adjacency& adj,
                 const geometry::FitRotationsOptions& fit, float* residuals) {
        backend.fit_rotations(P, Q, pairs, adj, fit, nullptr, residuals);
      },
      [&backend](const float* values, std::int64_t rows, std::int64_t cols, double p, float* out) {
        backend.percentile(values, rows, cols, p, out);
      });
}

}  // namespace arapd::gpu
