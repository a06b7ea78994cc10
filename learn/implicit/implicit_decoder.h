#pragma once
// The implicit shape decoder g(x, z) of the implicit path (paper section "Stage I:
// Pretraining": "the GenCorres shape decoder"; DeepSDF-style, Park et al. 2019): an MLP over
// [x, z] with `layers` hidden layers of width `width`, Softplus(beta = 100) activations (as IGR
// and GenCorres, so g is smooth and its gradient exists everywhere), and the input [x, z]
// concatenated again before hidden layer `skip`. Geometric initialization (Atzmon and Lipman
// 2020, SAL): at initialization g(x, z) ~ |x - centre| - radius for every z (the z columns of
// the first layer start at zero), a sphere around the data, so the zero level set exists from
// the first step.
//
// The training loss (implicit_loss): the squared algebraic distance g(p, z)^2 of the surface
// points (the paper's "squared algebraic distance"), plus what makes the zero level set a
// surface from points alone, IGR (Gropp et al. 2020): the eikonal term (|grad_x g| - 1)^2 at
// points near and away from the surface and, where the collection has normals,
// |grad_x g(p) - n_p|^2. A signed distance function of the surface has zero loss.

#include <vector>

#include <torch/torch.h>

#include "learn/implicit/implicit_decoder_kernels.h"

namespace arapd::learn {

struct ImplicitDecoderOptions {
  int latent_dim = 64;       // d
  int width = 512;           // hidden width (GenCorres: 512)
  int layers = 8;            // hidden layers (GenCorres: 8)
  int skip = 4;              // hidden layer that gets [x, z] concatenated to its input (0 = none)
  double init_radius = 1.0;  // the sphere of the geometric initialization, data units
  std::vector<double> init_centre = {0.0, 0.0, 0.0};
};

class ImplicitDecoderImpl : public torch::nn::Module {
 public:
  explicit ImplicitDecoderImpl(const ImplicitDecoderOptions& options);
  // x (B, Q, 3) query points, z (B, d) codes -> g (B, Q).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& z);
  const ImplicitDecoderOptions& options() const { return options_; }
  // The weights for the fused CPU forward of g(., z) (learn/implicit/implicit_decoder_kernels.h)
  // with the code z (d) folded into the first and the skip layer's biases.
  PackedDecoder pack(const torch::Tensor& z) const;

 private:
  ImplicitDecoderOptions options_;
  std::vector<torch::nn::Linear> hidden_;
  torch::nn::Linear out_{nullptr};
  torch::Tensor centre_;  // buffer (3)
};
TORCH_MODULE(ImplicitDecoder);

// grad_x g at x, (B, Q, 3), keeping the graph (so a loss on it trains the decoder). x must
// require grad and g must have been computed from it.
torch::Tensor spatial_gradient(const torch::Tensor& g, const torch::Tensor& x);

struct ImplicitLossWeights {
  // Weight of the squared algebraic distance mean g^2 (IGR's |g| has weight 1; squared, a
  // surface error of e metres costs e^2, so at the ~1 cm errors of training the normal term
  // dominates unless this is large; configs: implicit.surface_weight).
  double surface = 1.0;
  double eikonal = 0.1;  // lambda of (|grad g| - 1)^2 (IGR: 0.1)
  double normal = 1.0;   // tau of |grad g(p) - n_p|^2 (IGR: 1); used only with normals
};

// 0-d each, unweighted. IGR: surface (mean g^2), eikonal, normal (0 without normals). SALD
// (sald_loss): surface holds its distance term and eikonal its derivative term, normal is 0. kl:
// the VAE's KL term (0 for a plain autoencoder), weighted into total by implicit_batch_loss.
struct ImplicitLossTerms {
  torch::Tensor total, surface, eikonal, normal, kl;
  torch::Tensor distance;  // implicit.distance_weight's term (0 when off; implicit_batch_loss)
};

// The terms from the decoder's values and gradients: surface_values (B, P) = g(p, z) and
// surface_gradients (B, P, 3) at the surface points, normals (B, P, 3) or undefined,
// sample_gradients (B, Q, 3) = grad g at the off-surface samples. Means over points and
// shapes.
ImplicitLossTerms implicit_loss(const torch::Tensor& surface_values,
                                const torch::Tensor& surface_gradients,
                                const torch::Tensor& normals, const torch::Tensor& sample_gradients,
                                const ImplicitLossWeights& weights = {});

// SALD's data term (Atzmon and Lipman 2021, eq. 3 and 7; their VAE's loss): at samples x with
// the decoder's values (B, Q) and gradients (B, Q, 3), and the unsigned distance h (B, Q) to the
// shape's cloud with its gradient (B, Q, 3) (cloud_distance),
//   mean | |g(x)| - h(x) |  +  gradient_weight * mean min(|grad g - grad h|_1, |grad g + grad h|_1)
// Sign agnostic: g and -g have the same loss, and g = +-h has none. Returns {total, surface =
// the distance term, eikonal = the derivative term, normal = 0}.
ImplicitLossTerms sald_loss(const torch::Tensor& values, const torch::Tensor& gradients,
                            const torch::Tensor& distances, const torch::Tensor& distance_gradients,
                            double gradient_weight);

// The unsigned distance from query points x (B, Q, 3) to the clouds (B, N, 3), the nearest
// point's, and its gradient (x - nearest) / h (0 where h = 0), as SALD's point-cloud h_X. No
// gradient flows into either (they are data).
std::pair<torch::Tensor, torch::Tensor> cloud_distance(const torch::Tensor& x,
                                                       const torch::Tensor& clouds);

// The signed distance of query points x (B, Q, 3) to the tangent plane of their nearest cloud
// point q: n_q . (x - q), with the clouds (B, N, 3) and their unit normals (B, N, 3); without
// normals (undefined) the unsigned distance |x - q|. Near the surface it approximates the
// signed distance function the IGR terms aim at, so it tells g that a sample between two close
// surfaces (a hand beside the hip) is outside: IGR alone only constrains g there through the
// eikonal term. No gradient flows into it (data).
torch::Tensor cloud_plane_distance(const torch::Tensor& x, const torch::Tensor& clouds,
                                   const torch::Tensor& normals);

// Off-surface samples for the eikonal term: per surface point one Gaussian perturbation of
// standard deviation `near_sigma` (data units), plus `far_count` points uniform in the box
// [low, high]^3 per shape. points (B, P, 3) -> (B, P + far_count, 3).
torch::Tensor off_surface_samples(const torch::Tensor& points, double near_sigma, int far_count,
                                  double low, double high, at::Generator& generator);

}  // namespace arapd::learn
