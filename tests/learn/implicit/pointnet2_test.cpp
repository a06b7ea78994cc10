// The PointNet++ encoder of the implicit path (issue 18): its sampling and grouping against
// brute force, output shapes, invariance to the order of the points, gradients to every layer.
#include "learn/implicit/pointnet2.h"

#include <gtest/gtest.h>

#include <set>

#include "learn/common/config.h"
#include "learn/implicit/implicit_autoencoder.h"

namespace arapd::learn {
namespace {

PointNet2Options small_options() {
  PointNet2Options o;
  o.levels = {{64, 0.5, 8, {16, 32}}, {16, 1.0, 8, {32, 32}}};
  o.global_mlp = {32, 64};
  o.latent_dim = 12;
  return o;
}

TEST(PointNet2, BallQueryKeepsTheNearestInsideTheRadius) {
  torch::manual_seed(1);
  const torch::Tensor points = torch::rand({2, 57, 3});
  const torch::Tensor centres = points.narrow(1, 0, 5);
  const double radius = 0.3;
  const int K = 6;
  const torch::Tensor got = ball_query(centres, points, radius, K);
  ASSERT_EQ(got.sizes(), (std::vector<std::int64_t>{2, 5, K}));
  for (int b = 0; b < 2; ++b) {
    for (int s = 0; s < 5; ++s) {
      // Brute force: distances to every point, the K nearest within the radius.
      std::vector<std::pair<float, std::int64_t>> inside;
      for (int j = 0; j < 57; ++j) {
        const float d2 = (points[b][j] - centres[b][s]).square().sum().item<float>();
        if (d2 <= radius * radius) inside.emplace_back(d2, j);
      }
      std::sort(inside.begin(), inside.end());
      ASSERT_FALSE(inside.empty());
      EXPECT_EQ(got[b][s][0].item<std::int64_t>(), s);  // the centre itself, at distance 0
      for (int k = 0; k < K; ++k) {
        const std::int64_t expected =
            k < int(inside.size()) ? inside[std::size_t(k)].second : inside[0].second;
        EXPECT_EQ(got[b][s][k].item<std::int64_t>(), expected) << b << " " << s << " " << k;
      }
    }
  }
}

TEST(PointNet2, CentroidsAreDistinctAndStartFarthestFromTheMean) {
  torch::manual_seed(2);
  const torch::Tensor points = torch::randn({3, 200, 3});
  const torch::Tensor idx = sample_centroids(points, 40);
  ASSERT_EQ(idx.sizes(), (std::vector<std::int64_t>{3, 40}));
  for (int b = 0; b < 3; ++b) {
    std::set<std::int64_t> seen;
    for (int s = 0; s < 40; ++s) seen.insert(idx[b][s].item<std::int64_t>());
    EXPECT_EQ(seen.size(), 40u);
    const torch::Tensor far = (points[b] - points[b].mean(0)).square().sum(1).argmax();
    EXPECT_EQ(idx[b][0].item<std::int64_t>(), far.item<std::int64_t>());
  }
  EXPECT_THROW(sample_centroids(points, 201), std::invalid_argument);
}

TEST(PointNet2, CodeHasTheLatentSizeAndIgnoresThePointOrder) {
  torch::manual_seed(3);
  PointNet2Encoder encoder(small_options());
  const torch::Tensor points = torch::randn({4, 300, 3});
  const torch::Tensor z = encoder->forward(points);
  ASSERT_EQ(z.sizes(), (std::vector<std::int64_t>{4, 12}));
  EXPECT_TRUE(torch::isfinite(z).all().item<bool>());
  const torch::Tensor permuted = points.index_select(1, torch::randperm(300, torch::kLong));
  EXPECT_LT((encoder->forward(permuted) - z).abs().max().item<float>(), 1e-5f);
  // Different clouds get different codes.
  EXPECT_GT((z[0] - z[1]).abs().max().item<float>(), 1e-4f);
  // Too few points for the first level's sampling: a clear error.
  EXPECT_THROW(encoder->forward(torch::randn({1, 40, 3})), c10::Error);
}

TEST(PointNet2, GradientReachesEveryLayer) {
  torch::manual_seed(4);
  PointNet2Encoder encoder(small_options());
  encoder->forward(torch::randn({2, 128, 3})).square().sum().backward();
  for (const auto& p : encoder->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
}

// The VAE encoder of the SALD and GenCorres baselines (issue 19): encode() is the mean of
// q(z | P), the log-variance comes from its own head on the same pooled features, both
// invariant to the order of the points; a plain encoder has no such head.
TEST(ImplicitAutoencoder, VariationalEncoderGivesTheMeanAndALogVariance) {
  torch::manual_seed(2);
  Config config;
  config.autoencoder.architecture = AutoencoderArchitecture::kImplicit;
  config.autoencoder.latent_dim = 8;
  config.implicit.centroids = {32, 8};
  config.implicit.radii = {0.5, 1.0};
  config.implicit.neighbours = {8, 8};
  config.implicit.level_widths = {16, 32};
  config.implicit.global_width = 32;
  config.implicit.decoder_width = 16;
  config.implicit.decoder_layers = 2;
  config.implicit.decoder_skip = 1;
  const torch::Tensor points = torch::rand({3, 70, 3});
  ImplicitAutoencoder plain(config, torch::zeros({3}), torch::ones({3}));
  EXPECT_FALSE(plain->variational());
  EXPECT_THROW(plain->encode_distribution(points), c10::Error);
  config.autoencoder.variational = true;
  ImplicitAutoencoder vae(config, torch::zeros({3}), torch::ones({3}));
  ASSERT_TRUE(vae->variational());
  auto [mean, logvar] = vae->encode_distribution(points);
  ASSERT_EQ(mean.sizes(), (std::vector<std::int64_t>{3, 8}));
  ASSERT_EQ(logvar.sizes(), (std::vector<std::int64_t>{3, 8}));
  EXPECT_TRUE(torch::equal(vae->encode(points), mean));
  EXPECT_FALSE(torch::allclose(mean, logvar));
  const torch::Tensor shuffled = points.index_select(1, torch::randperm(70));
  EXPECT_TRUE(torch::allclose(vae->encode_distribution(shuffled).second, logvar, 1e-5, 1e-6));
  // The log-variance head trains: a loss on it reaches its weights and the encoder's.
  logvar.sum().backward();
  EXPECT_GT(vae->logvar_head->weight.grad().abs().sum().item<double>(), 0.0);
}

}  // namespace
}  // namespace arapd::learn
