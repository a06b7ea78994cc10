#pragma once
// A Gaussian mixture with known moments, the target of the generative-model tests (EDM and
// rectified flow recover it from samples).

#include <torch/torch.h>

namespace arapd::learn::testing {

struct Mixture {
  torch::Tensor means;    // (C, d)
  torch::Tensor weights;  // (C)
  double component_std;

  torch::Tensor sample(std::int64_t count, at::Generator& g) const {
    const torch::Tensor which = torch::multinomial(weights, count, true, g);
    return means.index_select(0, which) + component_std * torch::randn({count, means.size(1)}, g);
  }
  torch::Tensor mean() const { return (weights.view({-1, 1}) * means).sum(0); }
  torch::Tensor covariance() const {
    const torch::Tensor centred = means - mean();
    const auto d = means.size(1);
    return (weights.view({-1, 1, 1}) * centred.unsqueeze(2) * centred.unsqueeze(1)).sum(0) +
           component_std * component_std * torch::eye(d, torch::kDouble);
  }
};

inline torch::Tensor covariance_of(const torch::Tensor& x) {
  const torch::Tensor centred = x - x.mean(0);
  return centred.t().matmul(centred) / (x.size(0) - 1);
}

}  // namespace arapd::learn::testing
