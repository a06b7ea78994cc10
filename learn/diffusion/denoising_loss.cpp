#include "learn/diffusion/denoising_loss.h"

#include <cmath>

#include "learn/diffusion/rectified_flow.h"

namespace arapd::learn {

torch::Tensor denoising_loss(RunState& state, const torch::Tensor& z, double sigma_max) {
  if (state.config.diffusion.generator == Generator::kRectifiedFlow)
    return rectified_flow_loss(state.denoiser, z, state.generator,
                               rectified_flow_t_max(sigma_max, state.sigma_data));
  return bounded_edm_loss(state.denoiser, z, state.schedule(), state.generator, sigma_max);
}

torch::Tensor bounded_edm_loss(EDMPrecond& net, const torch::Tensor& z, const EdmSchedule& schedule,
                               at::Generator& generator, double sigma_max,
                               const torch::Tensor& condition) {
  if (!std::isfinite(sigma_max)) return edm_loss(net, z, schedule, generator, {}, condition);
  // ln sigma ~ N(p_mean, p_std^2) conditioned on sigma <= sigma_max, by the inverse CDF:
  // u ~ U(0, Phi(a)), a = (ln sigma_max - p_mean) / p_std, ln sigma = p_mean + p_std Phi^-1(u).
  const double a = (std::log(sigma_max) - schedule.p_mean) / schedule.p_std;
  const double cdf = 0.5 * std::erfc(-a / std::sqrt(2.0));
  const torch::Tensor u =
      (torch::rand({z.size(0)}, generator, torch::TensorOptions().dtype(torch::kDouble)) * cdf)
          .clamp_min(1e-300);
  const torch::Tensor normal = std::sqrt(2.0) * torch::erfinv(2.0 * u - 1.0);
  const torch::Tensor sigma =
      (schedule.p_mean + schedule.p_std * normal).exp().clamp_max(sigma_max).to(torch::kFloat);
  return edm_loss(net, z, schedule, generator, sigma.to(z.device()), condition);
}

}  // namespace arapd::learn
