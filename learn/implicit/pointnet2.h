#pragma once
// The PointNet++ shape encoder of the implicit path (paper section "Stage I: Pretraining":
// "we adopt PointNet++ as the shape encoder"; Qi et al. 2017, single-scale grouping). A point
// cloud (B, N, 3) goes through set-abstraction levels, each:
//   farthest-point sampling of `centroids` points (geometry/mesh/farthest_point_sampling.h,
//   started at the point farthest from the cloud's mean, so the choice does not depend on the
//   order of the points), a ball query of radius `radius` keeping the `neighbours` nearest
//   points inside the ball (padded with the centroid itself), a shared MLP (Linear + ReLU) on
//   [(p - c) / radius, features of p], and a max over the group;
// then a global level: the shared MLP on [centroid, features] and a max over all centroids, and
// a linear map to the latent code z (d). Every step is a function of the set of points, so the
// code is invariant to a permutation of the input (up to exact distance ties).
//
// Radii are in the data's units (metres for the built-in families).

#include <vector>

#include <torch/torch.h>

namespace arapd::learn {

struct SetAbstractionLevel {
  int centroids = 512;                   // points kept by farthest-point sampling (<= the input's)
  double radius = 0.2;                   // ball radius, data units (> 0)
  int neighbours = 32;                   // points per ball (>= 1)
  std::vector<int> mlp = {64, 64, 128};  // shared MLP widths (>= 1 each)
};

struct PointNet2Options {
  std::vector<SetAbstractionLevel> levels = {{512, 0.2, 32, {64, 64, 128}},
                                             {128, 0.4, 64, {128, 128, 256}}};
  std::vector<int> global_mlp = {256, 512, 1024};  // the group-all level's shared MLP
  int latent_dim = 64;                             // d
};

class PointNet2EncoderImpl : public torch::nn::Module {
 public:
  explicit PointNet2EncoderImpl(const PointNet2Options& options);
  // points (B, N, 3), float, N >= the first level's centroids -> z (B, d).
  torch::Tensor forward(const torch::Tensor& points) { return head(features(points)); }
  // The group-all level's max-pooled features (B, global_mlp.back()), before the linear map.
  torch::Tensor features(const torch::Tensor& points);
  // The linear map from those features to z.
  torch::Tensor head(const torch::Tensor& features) { return head_->forward(features); }
  const PointNet2Options& options() const { return options_; }

 private:
  PointNet2Options options_;
  std::vector<torch::nn::Sequential> level_mlps_;
  torch::nn::Sequential global_mlp_{nullptr};
  torch::nn::Linear head_{nullptr};
};
TORCH_MODULE(PointNet2Encoder);

// Farthest-point sampling per cloud: (B, S) int64 indices into points (B, N, 3), each cloud
// started at its point farthest from its mean. No gradient.
torch::Tensor sample_centroids(const torch::Tensor& points, int count);

// Ball query: for centroids (B, S, 3) in points (B, N, 3), the indices (B, S, K) of the K
// nearest points within `radius` (nearest first), padded with the nearest one (the centroid
// itself when it is one of the points). No gradient.
torch::Tensor ball_query(const torch::Tensor& centroids, const torch::Tensor& points, double radius,
                         int count);

// Linear + ReLU per width, applied to the last dimension (a PointNet shared MLP).
torch::nn::Sequential shared_mlp(int in, const std::vector<int>& widths);

// rows of values (B, N, C) at indices (B, ...) -> (B, ..., C).
torch::Tensor gather_points(const torch::Tensor& values, const torch::Tensor& indices);

}  // namespace arapd::learn
