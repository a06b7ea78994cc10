// The implicit decoder and its loss (issue 18): a sphere's exact signed distance has zero loss,
// the geometric initialization starts g as a sphere for every code, and a few hundred steps fit
// the decoder's zero level set to a point cloud.
#include "learn/implicit/implicit_decoder.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>

#include <cmath>

namespace arapd::learn {
namespace {

// Points and outward normals on a sphere of radius r about c.
std::pair<torch::Tensor, torch::Tensor> sphere_cloud(int count, double r, double c) {
  const torch::Tensor n = torch::nn::functional::normalize(
      torch::randn({1, count, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  return {c + r * n, n};
}

TEST(ImplicitLoss, ExactSignedDistanceOfASphereHasZeroLoss) {
  torch::manual_seed(1);
  const double r = 0.7;
  auto [p, n] = sphere_cloud(500, r, 0.0);
  auto sdf = [r](const torch::Tensor& x) {
    return x.norm(2, 2) - r;
  };
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(2);
  const torch::Tensor x_surface = p.clone().requires_grad_(true);
  const torch::Tensor samples =
      off_surface_samples(p, 0.05, 200, -1.5, 1.5, g).requires_grad_(true);
  const torch::Tensor g_surface = sdf(x_surface);
  const ImplicitLossTerms exact = implicit_loss(g_surface, spatial_gradient(g_surface, x_surface),
                                                n, spatial_gradient(sdf(samples), samples));
  EXPECT_LT(exact.total.item<double>(), 1e-10);
  // |x|^2 - r^2 has the same zero level set, but not a unit gradient: the eikonal and normal
  // terms see it.
  auto squared = [r](const torch::Tensor& x) {
    return x.square().sum(2) - r * r;
  };
  const torch::Tensor q_surface = squared(x_surface);
  const ImplicitLossTerms wrong = implicit_loss(q_surface, spatial_gradient(q_surface, x_surface),
                                                n, spatial_gradient(squared(samples), samples));
  EXPECT_LT(wrong.surface.item<double>(), 1e-10);
  EXPECT_GT(wrong.eikonal.item<double>(), 0.01);
  EXPECT_GT(wrong.normal.item<double>(), 0.01);
  // Without normals the normal term is 0.
  EXPECT_EQ(implicit_loss(q_surface, spatial_gradient(q_surface, x_surface), torch::Tensor(),
                          spatial_gradient(squared(samples), samples))
                .normal.item<double>(),
            0.0);
}

TEST(ImplicitDecoder, GeometricInitializationIsASphereForEveryCode) {
  torch::manual_seed(3);
  ImplicitDecoderOptions o;
  o.latent_dim = 8;
  o.width = 128;
  o.layers = 4;
  o.skip = 2;
  o.init_radius = 0.5;
  o.init_centre = {0.1, 0.0, -0.2};
  ImplicitDecoder decoder(o);
  const torch::Tensor centre = torch::tensor({{{0.1f, 0.0f, -0.2f}}});
  const torch::Tensor far = centre + torch::tensor({{{2.0f, 0.0f, 0.0f}}});
  const torch::Tensor x = torch::cat({centre, far}, 1);  // (1, 2, 3)
  const torch::Tensor g1 = decoder->forward(x, torch::randn({1, 8}));
  const torch::Tensor g2 = decoder->forward(x, torch::randn({1, 8}));
  EXPECT_LT((g1 - g2).abs().max().item<float>(), 1e-6f);  // independent of z at first
  EXPECT_LT(g1[0][0].item<float>(), 0.0f);                // inside at the centre
  EXPECT_GT(g1[0][1].item<float>(), 0.0f);                // outside far away
  EXPECT_THROW(decoder->forward(x, torch::randn({1, 7})), c10::Error);
}

TEST(ImplicitDecoder, FitsTheZeroLevelSetToAPointCloud) {
  torch::manual_seed(4);
  ImplicitDecoderOptions o;
  o.latent_dim = 4;
  o.width = 64;
  o.layers = 4;
  o.skip = 2;
  o.init_radius = 0.3;
  ImplicitDecoder decoder(o);
  torch::optim::Adam adam(decoder->parameters(), torch::optim::AdamOptions(1e-3));
  auto [p, n] = sphere_cloud(400, 0.6, 0.0);
  p = p * torch::tensor({1.0f, 0.7f, 0.5f});  // an ellipsoid, not the initial sphere
  const torch::Tensor z = torch::zeros({1, 4});
  at::Generator g = at::make_generator<at::CPUGeneratorImpl>(5);
  auto surface_error = [&] {
    torch::NoGradGuard no_grad;
    return decoder->forward(p, z).abs().mean().item<double>();
  };
  const double before = surface_error();
  for (int step = 0; step < 300; ++step) {
    adam.zero_grad();
    const torch::Tensor xs = p.clone().requires_grad_(true);
    const torch::Tensor samples = off_surface_samples(p, 0.05, 100, -1, 1, g).requires_grad_(true);
    const torch::Tensor gs = decoder->forward(xs, z);
    const torch::Tensor gq = decoder->forward(samples, z);
    implicit_loss(gs, spatial_gradient(gs, xs), torch::Tensor(), spatial_gradient(gq, samples))
        .total.backward();
    adam.step();
  }
  const double after = surface_error();
  EXPECT_LT(after, 0.2 * before) << before << " -> " << after;
  EXPECT_LT(after, 0.02);  // |g| on the surface, in the cloud's units (~1)
}

}  // namespace
}  // namespace arapd::learn
