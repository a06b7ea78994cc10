#include "learn/stages/scoring.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "gpu/r_deform.h"

namespace arapd::learn {

std::vector<std::vector<geometry::Index>> latent_neighbours(const torch::Tensor& codes,
                                                            const torch::Tensor& reference, int k,
                                                            bool exclude_self) {
  const std::int64_t M = codes.size(0), T = reference.size(0);
  const std::int64_t candidates = exclude_self ? T - 1 : T;
  if (k < 1 || k > candidates)
    throw std::invalid_argument("latent neighbours: k = " + std::to_string(k) + " but only " +
                                std::to_string(candidates) + " reference codes to choose from");
  torch::Tensor distance = torch::cdist(codes.to(torch::kCPU, torch::kDouble).unsqueeze(0),
                                        reference.to(torch::kCPU, torch::kDouble).unsqueeze(0))
                               .squeeze(0);
  if (exclude_self)
    distance =
        distance.masked_fill(torch::eye(T, torch::kBool), std::numeric_limits<double>::infinity());
  const torch::Tensor order =
      std::get<1>(distance.topk(k, /*dim=*/1, /*largest=*/false, /*sorted=*/true)).contiguous();
  const auto* index = order.data_ptr<std::int64_t>();
  std::vector<std::vector<geometry::Index>> closest(M);
  for (std::int64_t i = 0; i < M; ++i) closest[i].assign(index + i * k, index + (i + 1) * k);
  return closest;
}

double sigma_zero(const torch::Tensor& training_codes, double factor) {
  if (training_codes.size(0) < 2)
    throw std::invalid_argument("sigma_0 needs at least 2 training codes");
  torch::Tensor distance = torch::cdist(training_codes.to(torch::kCPU, torch::kDouble).unsqueeze(0),
                                        training_codes.to(torch::kCPU, torch::kDouble).unsqueeze(0))
                               .squeeze(0);
  distance = distance.masked_fill(torch::eye(distance.size(0), torch::kBool),
                                  std::numeric_limits<double>::infinity());
  return factor * std::get<0>(distance.min(1)).mean().item<double>();
}

std::vector<float> deformation_scores(gpu::Backend& backend, const torch::Tensor& shapes,
                                      const torch::Tensor& training_shapes,
                                      const std::vector<std::vector<geometry::Index>>& closest,
                                      const geometry::Adjacency& adjacency,
                                      const geometry::RDeformOptions& options) {
  const torch::Tensor P = shapes.to(torch::kCPU, torch::kFloat).contiguous();
  const torch::Tensor Q = training_shapes.to(torch::kCPU, torch::kFloat).contiguous();
  return gpu::r_deform(backend, {P.data_ptr<float>(), P.size(0), P.size(1)},
                       {Q.data_ptr<float>(), Q.size(0), Q.size(1)}, closest, adjacency, options);
}

double median(std::vector<float> values) {
  if (values.empty()) throw std::invalid_argument("median of no values");
  const std::size_t h = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + h, values.end());
  const double upper = values[h];
  if (values.size() % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + h);
  return 0.5 * (lower + upper);
}

torch::Tensor score_weights(const std::vector<float>& scores, double eta) {
  if (!(eta > 0)) throw std::invalid_argument("score weights: eta must be > 0");
  const torch::Tensor r =
      torch::tensor(std::vector<double>(scores.begin(), scores.end()), torch::kDouble);
  return (-(r.square()) / (2.0 * eta * eta)).exp().to(torch::kFloat);
}

}  // namespace arapd::learn
