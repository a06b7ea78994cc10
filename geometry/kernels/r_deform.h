#pragma once
// The deformation score r_deform of a shape (paper section "Stage III", "Mesh generative model").
//
// For shape b and its closest reference shape S_{i_b} (closest in latent space, found by the
// caller), r_i = r_deform^i(shape_b, S_{i_b}) of eq. Eq:Deformation:i is the per-vertex fitting
// residual (fit_rotations), and
//   r_deform(b) = the p_c-th percentile of {r_i} (nearest rank, see percentile.h; p_c = 80).
// Top-K variant (paper, "Discussion" paragraph of Stage III): the mean over the K closest
// reference shapes of that per-shape percentile. (The supplementary's combined rigid/similarity/
// affine energy with a k-th smallest over K shapes is not this function.)
// The similarity and affine fits of the appendix are selected by mode.

#include <cstdint>
#include <functional>
#include <vector>

#include "geometry/core/types.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

struct RDeformOptions {
  double p_c = 80.0;               // percentile of the residuals r_i, percent in [0, 100]
  FitMode mode = FitMode::kRigid;  // per-vertex map of eq. Eq:Deformation:i
  int top_k = 1;                   // closest reference shapes averaged; 1 = the closest only
};

// Scores every shape.
//   shapes     S shapes to score, n points each (float32 (S, n, 3)), any length unit
//   reference  T reference shapes (e.g. the training set), n points each
//   closest    S lists of indices into reference, closest first, each with >= top_k entries;
//              shape b is compared with closest[b][0 .. top_k)
//   adjacency  1-ring of the shared connectivity (n vertices)
// Returns S scores in the length unit of the shapes. Throws InputError on mismatched sizes,
// out-of-range indices, top_k < 1 or p_c outside [0, 100].
std::vector<float> r_deform(const ShapeStackView& shapes, const ShapeStackView& reference,
                            const std::vector<std::vector<Index>>& closest,
                            const Adjacency& adjacency, const RDeformOptions& options = {});

// The same score with the two kernels supplied by the caller (gpu/r_deform.h passes a kernel
// backend's): fit(P, Q, pairs, adjacency, options, residuals) writes P.num_shapes * n residuals
// as fit_rotations does (maps not needed), pct(values, rows, cols, p, out) as percentile does.
using FitResidualsFn = std::function<void(
    const ShapeStackView& P, const ShapeStackView& Q, const std::vector<Index>& pairs,
    const Adjacency& adjacency, const FitRotationsOptions& options, float* residuals)>;
using PercentileFn = std::function<void(const float* values, std::int64_t rows, std::int64_t cols,
                                        double p, float* out)>;
std::vector<float> r_deform(const ShapeStackView& shapes, const ShapeStackView& reference,
                            const std::vector<std::vector<Index>>& closest,
                            const Adjacency& adjacency, const RDeformOptions& options,
                            const FitResidualsFn& fit, const PercentileFn& pct);

}  // namespace arapd::geometry
