#include "learn/conditional/condition_encoder.h"

#include "learn/implicit/pointnet2.h"

namespace arapd::learn {

ConditionEncoderImpl::ConditionEncoderImpl(const ConditionalConfig& config)
    : tokens_(config.tokens),
      neighbours_(config.neighbours),
      width_(config.width),
      radius_(config.radius) {
  const int half = std::max(1, width_ / 2);
  local_ = register_module("local", shared_mlp(3, {half, half, width_}));
  token_ = register_module("token", shared_mlp(width_ + 3, {width_, width_}));
}

torch::Tensor ConditionEncoderImpl::forward(const torch::Tensor& points) {
  TORCH_CHECK(points.dim() == 3 && points.size(2) == 3,
              "ConditionEncoder: points must be (B, P, 3), got ", points.sizes());
  TORCH_CHECK(points.size(1) >= tokens_, "ConditionEncoder: ", tokens_, " tokens from views of ",
              points.size(1), " points");
  const torch::Tensor centres = gather_points(points, sample_centroids(points, tokens_));
  const torch::Tensor group = ball_query(centres, points, radius_, neighbours_);
  const torch::Tensor grouped = (gather_points(points, group) - centres.unsqueeze(2)) / radius_;
  const torch::Tensor local = std::get<0>(local_->forward(grouped).max(2));  // (B, T, w)
  const torch::Tensor tokens = token_->forward(torch::cat({local, centres}, 2));
  const torch::Tensor global = std::get<0>(tokens.max(1, /*keepdim=*/true));  // (B, 1, w)
  return torch::cat({tokens, global}, 1);
}

}  // namespace arapd::learn
