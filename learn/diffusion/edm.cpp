#include "learn/diffusion/edm.h"

#include <algorithm>
#include <cmath>

namespace arapd::learn {

EdmSchedule EdmSchedule::from_config(const DiffusionConfig& config, double sigma_data) {
  const double scale = sigma_data / 0.5;
  EdmSchedule s;
  s.sigma_data = sigma_data;
  s.p_mean = config.p_mean + std::log(scale);
  s.p_std = config.p_std;
  s.sigma_min = config.sigma_min * scale;
  s.sigma_max = config.sigma_max * scale;
  s.rho = config.rho;
  s.steps = config.steps;
  s.s_churn = config.s_churn;
  s.s_tmin = config.s_tmin * scale;
  s.s_tmax = config.s_tmax * scale;
  s.s_noise = config.s_noise;
  return s;
}

EDMPrecondImpl::EDMPrecondImpl(LatentDenoiser backbone, double sigma_data) {
  backbone_ = register_module("backbone", std::move(backbone));
  sigma_data_ = register_buffer("sigma_data", torch::tensor(sigma_data, torch::kFloat));
}

torch::Tensor EDMPrecondImpl::forward(const torch::Tensor& x, const torch::Tensor& sigma,
                                      const torch::Tensor& condition) {
  const torch::Tensor s = sigma.to(x.dtype()).reshape({-1, 1});
  const torch::Tensor sd = sigma_data_.to(x.dtype());
  const torch::Tensor denominator = s.square() + sd.square();
  const torch::Tensor c_skip = sd.square() / denominator;
  const torch::Tensor c_out = s * sd / denominator.sqrt();
  const torch::Tensor c_in = 1.0 / denominator.sqrt();
  const torch::Tensor c_noise = s.log() / 4.0;
  const torch::Tensor F = backbone_->forward(c_in * x, c_noise.reshape({-1}), condition);
  return c_skip * x + c_out * F;
}

torch::Tensor edm_loss(EDMPrecond& net, const torch::Tensor& z, const EdmSchedule& schedule,
                       at::Generator& generator, const torch::Tensor& sigma,
                       const torch::Tensor& condition) {
  const auto batch = z.size(0);
  torch::Tensor s = sigma;
  if (!s.defined()) {
    const torch::Tensor rnd_normal =
        torch::randn({batch, 1}, generator, z.options().device(torch::kCPU)).to(z.device());
    s = (rnd_normal * schedule.p_std + schedule.p_mean).exp();
  }
  s = s.to(z.dtype()).reshape({batch, 1});
  const double sd = schedule.sigma_data;
  const torch::Tensor weight = (s.square() + sd * sd) / (s * sd).square();
  const torch::Tensor n =
      torch::randn(z.sizes(), generator, z.options().device(torch::kCPU)).to(z.device()) * s;
  const torch::Tensor D = net->forward(z + n, s, condition);
  return weight * (D - z).square();
}

torch::Tensor edm_sigma_steps(const EdmSchedule& schedule) {
  const int N = schedule.steps;
  torch::Tensor i = torch::arange(N, torch::kDouble);
  const double max_inv = std::pow(schedule.sigma_max, 1.0 / schedule.rho);
  const double min_inv = std::pow(schedule.sigma_min, 1.0 / schedule.rho);
  torch::Tensor t = (max_inv + i / std::max(N - 1, 1) * (min_inv - max_inv)).pow(schedule.rho);
  return torch::cat({t, torch::zeros({1}, torch::kDouble)});
}

torch::Tensor edm_sample(EDMPrecond& net, std::int64_t count, const EdmSchedule& schedule,
                         at::Generator& generator, const torch::Device& device,
                         const torch::Tensor& condition) {
  torch::NoGradGuard no_grad;
  const std::int64_t d = net->backbone()->latent_dim();
  const torch::Tensor t_steps = edm_sigma_steps(schedule);
  const int N = schedule.steps;
  auto randn = [&](std::int64_t rows) {
    return torch::randn({rows, d}, generator, torch::TensorOptions().dtype(torch::kDouble))
        .to(device);
  };
  auto denoise = [&](const torch::Tensor& x, double t) {
    torch::Tensor sigma = torch::full({count}, t, torch::TensorOptions().device(device));
    return net->forward(x.to(torch::kFloat), sigma, condition).to(torch::kDouble);
  };
  // EDM Algorithm 2; x in double between network calls, as EDM's reference sampler does.
  torch::Tensor x_next = randn(count) * t_steps[0].item<double>();
  for (int i = 0; i < N; ++i) {
    const double t_cur = t_steps[i].item<double>();
    const double t_next = t_steps[i + 1].item<double>();
    const torch::Tensor x_cur = x_next;
    // Increase noise temporarily (churn): gamma_i = min(S_churn / N, sqrt(2) - 1) in range.
    const double gamma =
        (schedule.s_churn > 0 && t_cur >= schedule.s_tmin && t_cur <= schedule.s_tmax)
            ? std::min(schedule.s_churn / N, std::sqrt(2.0) - 1.0)
            : 0.0;
    const double t_hat = t_cur + gamma * t_cur;
    torch::Tensor x_hat = x_cur;
    if (gamma > 0)
      x_hat = x_cur + std::sqrt(t_hat * t_hat - t_cur * t_cur) * schedule.s_noise * randn(count);
    // Euler step.
    const torch::Tensor d_cur = (x_hat - denoise(x_hat, t_hat)) / t_hat;
    x_next = x_hat + (t_next - t_hat) * d_cur;
    // Second-order correction, except at the last step (t_next = 0).
    if (i < N - 1) {
      const torch::Tensor d_prime = (x_next - denoise(x_next, t_next)) / t_next;
      x_next = x_hat + (t_next - t_hat) * (0.5 * d_cur + 0.5 * d_prime);
    }
  }
  return x_next.to(torch::kFloat);
}

}  // namespace arapd::learn
