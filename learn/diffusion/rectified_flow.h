#pragma once
// Rectified flow (Liu, Gong and Liu 2023, "Flow Straight and Fast") in place of EDM: the
// AlterDiff ablation of the paper (section "Ablation Study"), on the same backbone and the same
// module as EDM (the EDMPrecond's backbone and its sigma_data buffer), so checkpoints, EMA and
// the Stage III weighting are shared.
//
// In units of sigma_data, u = z / sigma_data (z the centred code) and e ~ N(0, I):
//     x_t = (1 - t) u + t e,   t ~ U(0, t_max),   target velocity v = e - u,
//     loss = ||F(x_t, c_noise(t)) - v||^2,   c_noise(t) = ln(t / (1 - t)) / 4,
// i.e. the backbone sees the log noise-to-signal ratio on the same scale as EDM's ln(sigma) / 4.
// sigma <= sigma_0 of Stage III corresponds to t <= t_0 = r / (1 + r), r = sigma_0 / sigma_data.
// Sampling integrates dx/dt = F from t = 1 to 0 with Euler steps.

#include <torch/torch.h>

#include "learn/diffusion/edm.h"

namespace arapd::learn {

// t_0 of the bound sigma <= sigma_0 (see above); 1 for sigma_0 = infinity.
double rectified_flow_t_max(double sigma_0, double sigma_data);

// Unreduced loss (B, d) for centred codes z (B, d), t ~ U(0, t_max) from `generator`.
torch::Tensor rectified_flow_loss(EDMPrecond& net, const torch::Tensor& z, at::Generator& generator,
                                  double t_max = 1.0);

// `count` centred codes (count, d) by `steps` Euler steps from t = 1 to t = 0, under NoGrad.
torch::Tensor rectified_flow_sample(EDMPrecond& net, std::int64_t count, int steps,
                                    at::Generator& generator, const torch::Device& device);

}  // namespace arapd::learn
