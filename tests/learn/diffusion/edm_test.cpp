#include "learn/diffusion/edm.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>

#include <cmath>

#include "learn/mixture.h"

namespace arapd::learn {
namespace {

using testing::covariance_of;
using testing::Mixture;

DiffusionConfig mlp_config(int hidden, int layers) {
  DiffusionConfig c;
  c.architecture = DenoiserArchitecture::kMlp;
  c.mlp_hidden = hidden;
  c.mlp_layers = layers;
  return c;
}

TEST(EdmSchedule, ScalesTheConstantsToSigmaData) {
  DiffusionConfig c;
  const EdmSchedule s = EdmSchedule::from_config(c, 0.05);  // a tenth of EDM's 0.5
  EXPECT_DOUBLE_EQ(s.sigma_data, 0.05);
  EXPECT_NEAR(s.sigma_min, 0.0002, 1e-15);
  EXPECT_NEAR(s.sigma_max, 8.0, 1e-12);
  EXPECT_NEAR(std::exp(s.p_mean), std::exp(-1.2) * 0.1, 1e-12);
  EXPECT_EQ(s.p_std, 1.2);
  const EdmSchedule same = EdmSchedule::from_config(c, 0.5);
  EXPECT_DOUBLE_EQ(same.sigma_max, 80.0);
  EXPECT_DOUBLE_EQ(same.p_mean, -1.2);
}

TEST(EdmSigmaSteps, KarrasScheduleEndpointsAndMonotone) {
  DiffusionConfig c;
  c.steps = 18;
  const EdmSchedule s = EdmSchedule::from_config(c, 0.5);
  const torch::Tensor t = edm_sigma_steps(s);
  ASSERT_EQ(t.numel(), 19);
  EXPECT_NEAR(t[0].item<double>(), 80.0, 1e-9);
  EXPECT_NEAR(t[17].item<double>(), 0.002, 1e-12);
  EXPECT_EQ(t[18].item<double>(), 0.0);
  EXPECT_TRUE((t.slice(0, 1) < t.slice(0, 0, 18)).all().item<bool>());
  // rho = 7: the midpoint in sigma^(1/7) space.
  const double mid = std::pow(0.5 * (std::pow(80.0, 1 / 7.0) + std::pow(0.002, 1 / 7.0)), 7.0);
  c.steps = 3;
  EXPECT_NEAR(edm_sigma_steps(EdmSchedule::from_config(c, 0.5))[1].item<double>(), mid, 1e-9);
}

// Preconditioning (EDM Table 1): D(x; sigma) -> x as sigma -> 0 whatever the backbone says,
// and D(x; sigma) -> c_out F for large sigma, with c_skip, c_out, c_in as the formulas.
TEST(EdmPrecond, IdentityAsSigmaGoesToZeroAndCoefficients) {
  torch::manual_seed(3);
  DiffusionConfig c = mlp_config(32, 2);
  EDMPrecond net(LatentDenoiser(c, 6), 0.7);
  {  // a backbone with non-zero output, so the test does not rely on the zero init
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters()) p.normal_(0.0, 0.3);
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({5, 6});
  for (double sigma : {1e-4, 1e-6}) {
    const torch::Tensor D = net->forward(x, torch::full({5}, sigma));
    EXPECT_LT((D - x).abs().max().item<double>(), 20 * sigma) << sigma;
  }
  // c_skip(sigma_data) = 1/2: D = x/2 + c_out F(c_in x, c_noise) with c_out = sigma_data/sqrt2.
  const double sd = 0.7, sigma = 0.7;
  const torch::Tensor D = net->forward(x, torch::full({5}, sigma));
  const double c_in = 1 / std::sqrt(sigma * sigma + sd * sd);
  const torch::Tensor F = net->backbone()->forward(c_in * x, torch::full({5}, std::log(sigma) / 4));
  const torch::Tensor expected = 0.5 * x + sigma * sd / std::sqrt(sigma * sigma + sd * sd) * F;
  EXPECT_LT((D - expected).abs().max().item<double>(), 1e-5);
  EXPECT_NEAR(net->sigma_data(), 0.7, 1e-7);
}

TEST(EdmLoss, UnreducedAndWeightedByLambda) {
  torch::manual_seed(4);
  EDMPrecond net(LatentDenoiser(mlp_config(16, 1), 3), 0.5);
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(5);
  const torch::Tensor z = torch::randn({4, 3});
  const torch::Tensor sigma = torch::tensor({0.1, 0.5, 1.0, 2.0});
  const torch::Tensor loss = edm_loss(net, z, EdmSchedule::from_config({}, 0.5), generator, sigma);
  ASSERT_EQ(loss.sizes(), z.sizes());
  // With the zero-initialized output layer D = c_skip (z + n): check against that directly,
  // regenerating the same noise.
  at::Generator again = at::make_generator<at::CPUGeneratorImpl>(5);
  const torch::Tensor n = torch::randn({4, 3}, again) * sigma.view({4, 1});
  const torch::Tensor s = sigma.view({4, 1});
  const torch::Tensor c_skip = 0.25 / (s.square() + 0.25);
  const torch::Tensor lambda = (s.square() + 0.25) / (s * 0.5).square();
  const torch::Tensor expected = lambda * (c_skip * (z + n) - z).square();
  EXPECT_LT((loss - expected).abs().max().item<double>(), 1e-4);
}

// The sampler is deterministic without churn and seeded with it: the same seed gives the same
// codes, churn changes them, and every step stays finite (EDM Algorithm 2, S_churn > 0).
TEST(EdmSample, SeededDeterministicAndChurnChangesTheTrajectory) {
  torch::manual_seed(8);
  EDMPrecond net(LatentDenoiser(mlp_config(16, 1), 4), 0.5);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters()) p.normal_(0.0, 0.2);
  }
  DiffusionConfig c;
  c.steps = 8;
  const EdmSchedule plain = EdmSchedule::from_config(c, 0.5);
  c.s_churn = 40.0;
  const EdmSchedule churn = EdmSchedule::from_config(c, 0.5);
  auto draw = [&](const EdmSchedule& s, std::uint64_t seed) {
    at::Generator g = at::make_generator<at::CPUGeneratorImpl>(seed);
    return edm_sample(net, 16, s, g, torch::kCPU);
  };
  const torch::Tensor a = draw(plain, 1);
  EXPECT_EQ(a.sizes(), (std::vector<std::int64_t>{16, 4}));
  EXPECT_TRUE(torch::equal(a, draw(plain, 1)));
  const torch::Tensor b = draw(churn, 1);
  EXPECT_TRUE(torch::isfinite(b).all().item<bool>());
  EXPECT_TRUE(torch::equal(b, draw(churn, 1)));
  EXPECT_GT((a - b).abs().max().item<double>(), 1e-3);
}

// The EDM loss and the Heun sampler together recover a known Gaussian mixture: train on fresh
// mixture draws, sample, and compare mean and covariance (issue "Stage I", tests).
void expect_mixture_recovered(const Mixture& mixture, const DiffusionConfig& config, int steps,
                              double tolerance) {
  torch::set_num_threads(1);  // tiny matrices: one thread is faster here
  torch::manual_seed(11);
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(12);
  const auto d = mixture.means.size(1);
  const double sigma_data =
      mixture.sample(20000, g).std().item<double>();  // measured, as Stage I does
  const EdmSchedule schedule = EdmSchedule::from_config(config, sigma_data);
  EDMPrecond net(LatentDenoiser(config, static_cast<int>(d)), sigma_data);
  const double lr = 2e-3;
  torch::optim::Adam optimizer(net->parameters(), torch::optim::AdamOptions(lr));
  for (int step = 0; step < steps; ++step) {
    // Linear decay to 0: without it the last steps' noise tips the mode weights (0.57/0.43
    // instead of 0.5/0.5 seen at a constant rate).
    for (auto& group : optimizer.param_groups())
      static_cast<torch::optim::AdamOptions&>(group.options())
          .lr(lr * (1.0 - double(step) / steps));
    const torch::Tensor z = mixture.sample(256, g).to(torch::kFloat);
    optimizer.zero_grad();
    torch::Tensor loss = edm_loss(net, z, schedule, g).sum(1).mean();
    loss.backward();
    optimizer.step();
  }
  const torch::Tensor samples = edm_sample(net, 4000, schedule, g, torch::kCPU).to(torch::kDouble);
  const torch::Tensor mean_error = (samples.mean(0) - mixture.mean()).abs().max();
  const torch::Tensor cov_error = (covariance_of(samples) - mixture.covariance()).abs().max();
  const double scale = mixture.covariance().abs().max().item<double>();
  EXPECT_LT(mean_error.item<double>(), tolerance * std::sqrt(scale)) << samples.mean(0);
  EXPECT_LT(cov_error.item<double>(), tolerance * scale) << covariance_of(samples);
  // Bimodality: samples fall near a component, not between them.
  const torch::Tensor distance =
      std::get<0>(torch::cdist(samples, mixture.means).min(1));  // to the closest component mean
  EXPECT_LT(distance.median().item<double>(), 2.0 * mixture.component_std * std::sqrt(double(d)));
}

TEST(EdmGaussianMixture, TwoDimensionsTwoComponents) {
  Mixture mixture{torch::tensor({{-1.5, 0.5}, {1.5, 0.5}}, torch::kDouble),
                  torch::tensor({0.5, 0.5}, torch::kDouble), 0.3};
  expect_mixture_recovered(mixture, mlp_config(64, 3), 1000, 0.1);
}

TEST(EdmGaussianMixture, EightDimensionsThreeComponentsTransformer) {
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(2);
  Mixture mixture{2.0 * torch::randn({3, 8}, g).to(torch::kDouble),
                  torch::tensor({0.5, 0.3, 0.2}, torch::kDouble), 0.4};
  DiffusionConfig config;
  config.tokens = 4;
  config.width = 32;
  config.depth = 2;
  config.heads = 2;
  config.ff_width = 64;
  expect_mixture_recovered(mixture, config, 1000, 0.1);
}

}  // namespace
}  // namespace arapd::learn
