#pragma once
// Stage III's scores and weights (paper section "Stage III: Latent Diffusion Optimization"):
//   r_deform(z)  decode z, take the training shape closest to z in latent space (excluding z's
//                own shape for a training code), fit a rotation (or similarity / affine map) per
//                vertex, and take the p_c-th percentile of the residuals; the mean over the
//                top_k closest shapes in the top-K variant. The fits and the percentile run on the
//                kernel backend (gpu/r_deform.h), so `--gpu-backend` reaches them.
//   eta          the median r_deform over the training codes;
//   w(z)         exp(-r_deform(z)^2 / (2 eta^2));
//   sigma_0      half (scoring.sigma0_factor) the mean distance of a training code to its
//                nearest other training code.

#include <vector>

#include <torch/torch.h>

#include "geometry/core/types.h"
#include "geometry/kernels/r_deform.h"
#include "geometry/mesh/adjacency.h"
#include "gpu/backend.h"

namespace arapd::learn {

// For every row of `codes` (M, d), the indices of the k rows of `reference` (T, d) closest in
// Euclidean distance, closest first. exclude_self: codes are reference itself and row i never
// lists i. Throws std::invalid_argument when fewer than k candidates exist.
std::vector<std::vector<geometry::Index>> latent_neighbours(const torch::Tensor& codes,
                                                            const torch::Tensor& reference, int k,
                                                            bool exclude_self);

// factor * the mean over training codes (T >= 2) of the distance to the nearest other code.
double sigma_zero(const torch::Tensor& training_codes, double factor);

// r_deform of shapes (M, n, 3) against the training shapes (T, n, 3) (float tensors, moved to
// the CPU; the data's units), comparing shape b with reference shapes
// closest[b][0 .. options.top_k) (the run's scoring.r_deform).
std::vector<float> deformation_scores(gpu::Backend& backend, const torch::Tensor& shapes,
                                      const torch::Tensor& training_shapes,
                                      const std::vector<std::vector<geometry::Index>>& closest,
                                      const geometry::Adjacency& adjacency,
                                      const geometry::RDeformOptions& options);

// The median of the values (the mean of the middle two for an even count); throws
// std::invalid_argument when empty.
double median(std::vector<float> values);

// w = exp(-r^2 / (2 eta^2)) per score; eta > 0.
torch::Tensor score_weights(const std::vector<float>& scores, double eta);

}  // namespace arapd::learn
