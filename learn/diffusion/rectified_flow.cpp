#include "learn/diffusion/rectified_flow.h"

#include <cmath>
#include <limits>

namespace arapd::learn {
namespace {

// Keeps ln(t / (1 - t)) finite at the ends of [0, 1].
constexpr double kTimeClamp = 1e-5;

torch::Tensor velocity(EDMPrecond& net, const torch::Tensor& x, const torch::Tensor& t) {
  const torch::Tensor tc = t.clamp(kTimeClamp, 1.0 - kTimeClamp);
  const torch::Tensor c_noise = (tc / (1.0 - tc)).log() / 4.0;
  return net->backbone()->forward(x, c_noise.reshape({-1}));
}

}  // namespace

double rectified_flow_t_max(double sigma_0, double sigma_data) {
  if (!std::isfinite(sigma_0)) return 1.0;
  const double r = sigma_0 / sigma_data;
  return r / (1.0 + r);
}

torch::Tensor rectified_flow_loss(EDMPrecond& net, const torch::Tensor& z, at::Generator& generator,
                                  double t_max) {
  const auto batch = z.size(0);
  const double sd = net->sigma_data();
  const auto cpu = z.options().device(torch::kCPU);
  const torch::Tensor t = (torch::rand({batch, 1}, generator, cpu) * t_max).to(z.device());
  const torch::Tensor e = torch::randn(z.sizes(), generator, cpu).to(z.device());
  const torch::Tensor u = z / sd;
  const torch::Tensor x = (1.0 - t) * u + t * e;
  return (velocity(net, x, t) - (e - u)).square();
}

torch::Tensor rectified_flow_sample(EDMPrecond& net, std::int64_t count, int steps,
                                    at::Generator& generator, const torch::Device& device) {
  torch::NoGradGuard no_grad;
  const std::int64_t d = net->backbone()->latent_dim();
  torch::Tensor x =
      torch::randn({count, d}, generator, torch::TensorOptions().dtype(torch::kFloat)).to(device);
  for (int i = 0; i < steps; ++i) {
    const double t = 1.0 - double(i) / steps, t_next = 1.0 - double(i + 1) / steps;
    const torch::Tensor tt = torch::full({count}, t, x.options());
    x = x + (t_next - t) * velocity(net, x, tt);
  }
  return x * net->sigma_data();
}

}  // namespace arapd::learn
