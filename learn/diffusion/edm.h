#pragma once
// EDM (Karras et al. 2022, "Elucidating the Design Space of Diffusion-Based Generative Models")
// in the latent space: the preconditioning wrapper (EDM Table 1, "Ours" column), the training
// loss (EDM eq. 2 with the weighting lambda(sigma) and the log-normal sigma distribution) and the
// Heun sampler (EDM Algorithm 2). Paper section "Stage I: Pretraining"; DESIGN.md section 2 gives
// the constants. sigma_data is measured from the training codes, and the constants given for
// sigma_data = 0.5 are scaled by sigma_data / 0.5 (EdmSchedule).

#include <torch/torch.h>

#include "learn/common/config.h"
#include "learn/diffusion/denoiser.h"

namespace arapd::learn {

// The noise constants of a run: the config's values scaled to the measured sigma_data.
struct EdmSchedule {
  double sigma_data = 0.5;  // std of the (centred) training codes
  double p_mean = -1.2;     // mean of ln(sigma) in training, already shifted by ln(scale)
  double p_std = 1.2;       // std of ln(sigma)
  double sigma_min = 0.002, sigma_max = 80.0, rho = 7.0;  // sampling range, already scaled
  int steps = 18;                                         // Heun steps
  double s_churn = 0.0, s_tmin = 0.0, s_tmax = 1e30, s_noise = 1.0;  // churn (EDM Alg. 2)

  // scale = sigma_data / 0.5 applied to sigma_min, sigma_max, s_tmin, s_tmax and exp(p_mean).
  static EdmSchedule from_config(const DiffusionConfig& config, double sigma_data);
};

// D(x; sigma) = c_skip(sigma) x + c_out(sigma) F(c_in(sigma) x, c_noise(sigma)) with
// c_skip = sigma_data^2 / (sigma^2 + sigma_data^2), c_out = sigma sigma_data / sqrt(sigma^2 +
// sigma_data^2), c_in = 1 / sqrt(sigma^2 + sigma_data^2), c_noise = ln(sigma) / 4.
// sigma_data is a buffer, saved with the module.
class EDMPrecondImpl : public torch::nn::Module {
 public:
  EDMPrecondImpl(LatentDenoiser backbone, double sigma_data);

  // x: (B, d) noisy codes; sigma: (B) or (B, 1) noise levels; condition as LatentDenoiser.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& sigma,
                        const torch::Tensor& condition = {});

  double sigma_data() const { return sigma_data_.item<double>(); }
  LatentDenoiser& backbone() { return backbone_; }

 private:
  LatentDenoiser backbone_{nullptr};
  torch::Tensor sigma_data_;  // 0-d buffer
};
TORCH_MODULE(EDMPrecond);

// EDM's training loss for clean codes z (B, d), unreduced: (B, d) values
// lambda(sigma) (D(z + n; sigma) - z)^2 with ln sigma ~ N(p_mean, p_std^2), n ~ N(0, sigma^2 I),
// lambda = (sigma^2 + sigma_data^2) / (sigma sigma_data)^2. `sigma` (B), when defined, fixes the
// noise levels instead of drawing them (Stage III draws its own, restricted to sigma <= sigma_0).
torch::Tensor edm_loss(EDMPrecond& net, const torch::Tensor& z, const EdmSchedule& schedule,
                       at::Generator& generator, const torch::Tensor& sigma = {},
                       const torch::Tensor& condition = {});

// EDM's time steps: t_i = (sigma_max^(1/rho) + i/(N-1) (sigma_min^(1/rho) - sigma_max^(1/rho)))^rho
// for i < N, and t_N = 0. Returns N + 1 values (double).
torch::Tensor edm_sigma_steps(const EdmSchedule& schedule);

// Draws `count` codes (count, d) with the Heun sampler (EDM Algorithm 2, churn optional), under
// NoGrad, on `device`. `condition` (count, T_c, c) for a conditional model.
torch::Tensor edm_sample(EDMPrecond& net, std::int64_t count, const EdmSchedule& schedule,
                         at::Generator& generator, const torch::Device& device,
                         const torch::Tensor& condition = {});

}  // namespace arapd::learn
