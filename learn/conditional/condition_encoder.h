#pragma once
// The condition encoder of conditional generation (paper section "Conditional Generation": the
// condition c of D(z + n; sigma, c) is a partial point cloud). A view (B, P, 3) becomes T + 1
// tokens (B, T + 1, width) for the latent denoiser, which attends to them as prefix tokens
// beside the latent and noise tokens (learn/diffusion/denoiser.h; the in-context conditioning
// of Peebles & Xie's DiT, which Diffusion-SDF's transformer denoiser also uses for its partial
// point-cloud condition):
//   one PointNet++ set-abstraction level (learn/implicit/pointnet2.h, Qi et al. 2017): T
//   farthest-point centroids c of the view, the `neighbours` nearest points within `radius` of
//   each, a shared MLP on (p - c) / radius and a max over the group, then a second shared MLP on
//   [that feature, c] so each token knows where its part of the scan is: T local tokens;
//   and one global token, the max of the local tokens over T (PointNet's global feature).
// Every step is a function of the set of points, so the tokens (and the denoiser, which adds no
// positions to condition tokens) are invariant to a permutation of the view's points up to
// exact distance ties. Coordinates are in the data's units and frame: a scan must be in the
// collection's frame (arapd-complete checks its extent).

#include <torch/torch.h>

#include "learn/common/config.h"

namespace arapd::learn {

class ConditionEncoderImpl : public torch::nn::Module {
 public:
  // tokens, radius, neighbours and width from the config's [conditional].
  explicit ConditionEncoderImpl(const ConditionalConfig& config);
  // points (B, P, 3), P >= tokens -> (B, tokens + 1, width).
  torch::Tensor forward(const torch::Tensor& points);
  int width() const { return width_; }

 private:
  int tokens_, neighbours_, width_;
  double radius_;
  torch::nn::Sequential local_{nullptr}, token_{nullptr};
};
TORCH_MODULE(ConditionEncoder);

}  // namespace arapd::learn
