#include "learn/diffusion/denoiser.h"

#include <gtest/gtest.h>

namespace arapd::learn {
namespace {

DiffusionConfig transformer_config() {
  DiffusionConfig c;
  c.tokens = 4;
  c.width = 16;
  c.depth = 2;
  c.heads = 2;
  c.ff_width = 32;
  return c;
}

TEST(NoiseEmbedding, CosSinPairsOfGeometricFrequencies) {
  const torch::Tensor e = noise_embedding(torch::tensor({0.0f, 1.0f}), 8);
  ASSERT_EQ(e.sizes(), (std::vector<std::int64_t>{2, 8}));
  EXPECT_NEAR(e[0][0].item<double>(), 1.0, 1e-7);  // cos(0)
  EXPECT_NEAR(e[0][4].item<double>(), 0.0, 1e-7);  // sin(0)
  EXPECT_NEAR(e[1][0].item<double>(), std::cos(1.0), 1e-6);
  EXPECT_NEAR(e[1][5].item<double>(), std::sin(0.1), 1e-6);  // f_1 = 10000^(-1/4) = 0.1
}

TEST(LatentDenoiser, TransformerStartsAtZeroAndDependsOnNoiseLevelOnceTrained) {
  torch::manual_seed(1);
  LatentDenoiser net(transformer_config(), 12);
  const torch::Tensor x = torch::randn({3, 12});
  const torch::Tensor F = net->forward(x, torch::zeros({3}));
  ASSERT_EQ(F.sizes(), x.sizes());
  EXPECT_EQ(F.abs().max().item<double>(), 0.0);  // zero-initialized output projection
  {
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters()) p.normal_(0.0, 0.2);
  }
  const torch::Tensor a = net->forward(x, torch::full({3}, -1.0));
  const torch::Tensor b = net->forward(x, torch::full({3}, 1.0));
  EXPECT_GT((a - b).abs().max().item<double>(), 1e-4);
  // Rows are independent: one row's output does not change with another's input.
  torch::Tensor x2 = x.clone();
  x2[2] += 1.0;
  const torch::Tensor c = net->forward(x2, torch::full({3}, -1.0));
  EXPECT_LT((a.narrow(0, 0, 2) - c.narrow(0, 0, 2)).abs().max().item<double>(), 1e-6);
}

TEST(LatentDenoiser, ConditionTokensChangeTheOutputAndAreChecked) {
  torch::manual_seed(2);
  LatentDenoiser conditional(transformer_config(), 8, /*condition_dim=*/5);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : conditional->parameters()) p.normal_(0.0, 0.2);
  }
  const torch::Tensor x = torch::randn({2, 8});
  const torch::Tensor a = conditional->forward(x, torch::zeros({2}), torch::randn({2, 3, 5}));
  const torch::Tensor b = conditional->forward(x, torch::zeros({2}), torch::randn({2, 3, 5}));
  EXPECT_GT((a - b).abs().max().item<double>(), 1e-4);
  EXPECT_THROW(conditional->forward(x, torch::zeros({2})), c10::Error);
  LatentDenoiser unconditional(transformer_config(), 8);
  EXPECT_THROW(unconditional->forward(x, torch::zeros({2}), torch::randn({2, 3, 5})), c10::Error);
}

TEST(LatentDenoiser, TokensMustDivideLatentDim) {
  EXPECT_THROW(LatentDenoiser(transformer_config(), 10), c10::Error);
}

TEST(LatentDenoiser, MlpVariantShapes) {
  DiffusionConfig c;
  c.architecture = DenoiserArchitecture::kMlp;
  c.mlp_hidden = 16;
  c.mlp_layers = 2;
  LatentDenoiser net(c, 5);
  EXPECT_EQ(net->forward(torch::randn({4, 5}), torch::zeros({4})).sizes(),
            (std::vector<std::int64_t>{4, 5}));
}

}  // namespace
}  // namespace arapd::learn
