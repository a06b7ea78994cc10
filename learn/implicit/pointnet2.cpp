#include "learn/implicit/pointnet2.h"

#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "geometry/mesh/farthest_point_sampling.h"

namespace arapd::learn {
torch::nn::Sequential shared_mlp(int in, const std::vector<int>& widths) {
  torch::nn::Sequential mlp;
  for (int w : widths) {
    mlp->push_back(torch::nn::Linear(in, w));
    mlp->push_back(torch::nn::ReLU());
    in = w;
  }
  return mlp;
}

torch::Tensor sample_centroids(const torch::Tensor& points, int count) {
  torch::NoGradGuard no_grad;
  const torch::Tensor cpu = points.detach().to(torch::kCPU, torch::kFloat).contiguous();
  const std::int64_t B = cpu.size(0), N = cpu.size(1);
  if (count < 1 || count > N)
    throw std::invalid_argument("sample_centroids: " + std::to_string(count) +
                                " centroids from clouds of " + std::to_string(N) + " points");
  // The start: the point farthest from the cloud's mean (a function of the set, not the order).
  const torch::Tensor start =
      (cpu - cpu.mean(1, /*keepdim=*/true)).square().sum(2).argmax(1);  // (B)
  torch::Tensor out = torch::empty({B, count}, torch::kLong);
  auto rows = out.accessor<std::int64_t, 2>();
  for (std::int64_t b = 0; b < B; ++b) {
    const Eigen::Map<const geometry::MatrixX3f> P(cpu[b].data_ptr<float>(), N, 3);
    geometry::FarthestPointSamplingOptions options;
    options.start = start[b].item<std::int64_t>();
    const std::vector<geometry::Index> picked =
        geometry::farthest_point_sampling(P, count, options);
    for (int s = 0; s < count; ++s) rows[b][s] = picked[std::size_t(s)];
  }
  return out.to(points.device());
}

torch::Tensor ball_query(const torch::Tensor& centroids, const torch::Tensor& points, double radius,
                         int count) {
  torch::NoGradGuard no_grad;
  const std::int64_t N = points.size(1);
  const int K = static_cast<int>(std::min<std::int64_t>(count, N));
  // Squared distances (B, S, N); outside the ball: +inf, so topk takes those last.
  torch::Tensor d2 = (centroids.unsqueeze(2) - points.unsqueeze(1)).square().sum(3);
  d2 = d2.masked_fill(d2 > radius * radius, std::numeric_limits<float>::infinity());
  auto [values, indices] = d2.topk(K, /*dim=*/2, /*largest=*/false, /*sorted=*/true);
  const torch::Tensor nearest = indices.narrow(2, 0, 1).expand_as(indices);
  indices = torch::where(torch::isinf(values), nearest, indices);
  if (K < count) {  // fewer points than asked: pad with the nearest
    indices = torch::cat({indices, nearest.narrow(2, 0, 1).expand({-1, -1, count - K})}, 2);
  }
  return indices;
}

torch::Tensor gather_points(const torch::Tensor& values, const torch::Tensor& indices) {
  const std::int64_t B = values.size(0), C = values.size(2);
  std::vector<std::int64_t> shape = indices.sizes().vec();
  const torch::Tensor flat = indices.reshape({B, -1, 1}).expand({-1, -1, C});
  shape.push_back(C);
  return values.gather(1, flat).view(shape);
}

PointNet2EncoderImpl::PointNet2EncoderImpl(const PointNet2Options& options) : options_(options) {
  if (options.levels.empty() || options.global_mlp.empty() || options.latent_dim < 1)
    throw std::invalid_argument(
        "PointNet2Encoder: needs at least one level, a global MLP and latent_dim >= 1");
  int channels = 0;  // features beside the coordinates
  for (std::size_t l = 0; l < options.levels.size(); ++l) {
    const SetAbstractionLevel& level = options.levels[l];
    if (level.mlp.empty() || level.centroids < 1 || level.neighbours < 1 || !(level.radius > 0))
      throw std::invalid_argument("PointNet2Encoder: level " + std::to_string(l) +
                                  " needs centroids, neighbours >= 1, radius > 0 and an MLP");
    level_mlps_.push_back(
        register_module("level" + std::to_string(l), shared_mlp(3 + channels, level.mlp)));
    channels = level.mlp.back();
  }
  // Not "global": a Python keyword, which the archive's TorchScript reader rejects on load.
  global_mlp_ = register_module("group_all", shared_mlp(3 + channels, options.global_mlp));
  head_ = register_module("head", torch::nn::Linear(options.global_mlp.back(), options.latent_dim));
}

torch::Tensor PointNet2EncoderImpl::features(const torch::Tensor& points) {
  TORCH_CHECK(points.dim() == 3 && points.size(2) == 3,
              "PointNet2Encoder: points must be (B, N, 3), got ", points.sizes());
  torch::Tensor xyz = points, features;  // features (B, N, C) after the first level
  for (std::size_t l = 0; l < options_.levels.size(); ++l) {
    const SetAbstractionLevel& level = options_.levels[l];
    TORCH_CHECK(level.centroids <= xyz.size(1), "PointNet2Encoder: level ", l, " samples ",
                level.centroids, " centroids from ", xyz.size(1), " points");
    const torch::Tensor centre_index = sample_centroids(xyz, level.centroids);  // (B, S)
    const torch::Tensor centres = gather_points(xyz, centre_index);             // (B, S, 3)
    const torch::Tensor group = ball_query(centres, xyz, level.radius, level.neighbours);
    torch::Tensor grouped =
        (gather_points(xyz, group) - centres.unsqueeze(2)) / level.radius;  // (B, S, K, 3)
    if (features.defined()) grouped = torch::cat({grouped, gather_points(features, group)}, 3);
    features = std::get<0>(level_mlps_[l]->forward(grouped).max(2));  // (B, S, C)
    xyz = centres;
  }
  return std::get<0>(global_mlp_->forward(torch::cat({xyz, features}, 2)).max(1));  // (B, C)
}

}  // namespace arapd::learn
