// Rectified flow (the AlterDiff ablation): the loss is the velocity regression it claims, the
// noise bound t_max follows sigma_0, and loss + Euler sampler recover a known Gaussian mixture.
#include "learn/diffusion/rectified_flow.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>

#include <cmath>

#include "learn/mixture.h"

namespace arapd::learn {
namespace {

DiffusionConfig small_mlp() {
  DiffusionConfig c;
  c.architecture = DenoiserArchitecture::kMlp;
  c.mlp_hidden = 64;
  c.mlp_layers = 3;
  return c;
}

TEST(RectifiedFlow, TimeBoundFollowsSigmaZero) {
  EXPECT_DOUBLE_EQ(rectified_flow_t_max(1.0, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(rectified_flow_t_max(0.5, 2.0), 0.2);
  EXPECT_DOUBLE_EQ(rectified_flow_t_max(std::numeric_limits<double>::infinity(), 1.0), 1.0);
}

// An untrained backbone outputs 0 (its output projection starts at zero), so the loss is the
// squared target velocity ||e - u||^2: its mean over many draws is d (1 + |u|^2 / d) for u fixed.
TEST(RectifiedFlow, LossIsTheVelocityRegression) {
  torch::manual_seed(1);
  EDMPrecond net(LatentDenoiser(small_mlp(), 4), 2.0);
  // Zero the whole network so F = 0 exactly.
  {
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters()) p.zero_();
  }
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(3);
  const torch::Tensor z = torch::full({20000, 4}, 2.0);  // u = z / sigma_data = 1
  const torch::Tensor loss = rectified_flow_loss(net, z, g);
  EXPECT_EQ(loss.sizes(), z.sizes());
  EXPECT_NEAR(loss.sum(1).mean().item<double>(), 4.0 * (1.0 + 1.0), 0.1);
}

TEST(RectifiedFlow, SampleIsSeededAndShaped) {
  torch::manual_seed(2);
  EDMPrecond net(LatentDenoiser(small_mlp(), 6), 0.7);
  at::Generator a = at::make_generator<at::CPUGeneratorImpl>(5);
  at::Generator b = at::make_generator<at::CPUGeneratorImpl>(5);
  const torch::Tensor x = rectified_flow_sample(net, 9, 4, a, torch::kCPU);
  EXPECT_EQ(x.sizes(), (std::vector<std::int64_t>{9, 6}));
  EXPECT_TRUE(torch::equal(x, rectified_flow_sample(net, 9, 4, b, torch::kCPU)));
}

TEST(RectifiedFlowGaussianMixture, TwoDimensionsTwoComponents) {
  torch::set_num_threads(1);
  torch::manual_seed(11);
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(12);
  const testing::Mixture mixture{torch::tensor({{-1.5, 0.5}, {1.5, 0.5}}, torch::kDouble),
                                 torch::tensor({0.5, 0.5}, torch::kDouble), 0.3};
  const double sigma_data = mixture.sample(20000, g).std().item<double>();
  const torch::Tensor centre = mixture.mean().to(torch::kFloat);
  EDMPrecond net(LatentDenoiser(small_mlp(), 2), sigma_data);
  const double lr = 2e-3;
  const int steps = 1500;
  torch::optim::Adam optimizer(net->parameters(), torch::optim::AdamOptions(lr));
  for (int step = 0; step < steps; ++step) {
    for (auto& group : optimizer.param_groups())
      static_cast<torch::optim::AdamOptions&>(group.options())
          .lr(lr * (1.0 - double(step) / steps));
    const torch::Tensor z = mixture.sample(256, g).to(torch::kFloat) - centre;
    optimizer.zero_grad();
    torch::Tensor loss = rectified_flow_loss(net, z, g).sum(1).mean();
    loss.backward();
    optimizer.step();
  }
  const torch::Tensor samples =
      (rectified_flow_sample(net, 4000, 32, g, torch::kCPU) + centre).to(torch::kDouble);
  const double scale = mixture.covariance().abs().max().item<double>();
  EXPECT_LT((samples.mean(0) - mixture.mean()).abs().max().item<double>(), 0.1 * std::sqrt(scale));
  EXPECT_LT((testing::covariance_of(samples) - mixture.covariance()).abs().max().item<double>(),
            0.15 * scale)
      << testing::covariance_of(samples);
  const torch::Tensor distance = std::get<0>(torch::cdist(samples, mixture.means).min(1));
  EXPECT_LT(distance.median().item<double>(), 2.0 * mixture.component_std * std::sqrt(2.0));
}

}  // namespace
}  // namespace arapd::learn
