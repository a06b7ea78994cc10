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
  // The total is the weighted sum; a shrunken sphere's surface term carries its weight.
  const torch::Tensor s_surface = sdf(x_surface) + 0.01;
  ImplicitLossWeights weights;
  weights.surface = 100.0;
  const ImplicitLossTerms shrunk =
      implicit_loss(s_surface, spatial_gradient(s_surface, x_surface), n,
                    spatial_gradient(sdf(samples), samples), weights);
  EXPECT_NEAR(shrunk.surface.item<double>(), 1e-4, 1e-8);
  EXPECT_NEAR(shrunk.total.item<double>(),
              100.0 * shrunk.surface.item<double>() +
                  weights.eikonal * shrunk.eikonal.item<double>() +
                  weights.normal * shrunk.normal.item<double>(),
              1e-9);
  // Without normals the normal term is 0.
  EXPECT_EQ(implicit_loss(q_surface, spatial_gradient(q_surface, x_surface), torch::Tensor(),
                          spatial_gradient(squared(samples), samples))
                .normal.item<double>(),
            0.0);
}

// SALD's h_X: the distance to the nearest cloud point and the unit vector from it, as a brute
// force over the cloud finds them, on awkward sizes.
TEST(SaldLoss, CloudDistanceIsTheNearestPointsAndItsDirection) {
  torch::manual_seed(3);
  const torch::Tensor clouds = torch::randn({2, 37, 3});
  const torch::Tensor x = torch::randn({2, 11, 3});
  auto [h, gradient] = cloud_distance(x, clouds);
  ASSERT_EQ(h.sizes(), (std::vector<std::int64_t>{2, 11}));
  ASSERT_EQ(gradient.sizes(), (std::vector<std::int64_t>{2, 11, 3}));
  for (int b = 0; b < 2; ++b) {
    for (int q = 0; q < 11; ++q) {
      double best = 1e30;
      torch::Tensor nearest;
      for (int i = 0; i < 37; ++i) {
        const double dist = (x[b][q] - clouds[b][i]).norm().item<double>();
        if (dist < best) best = dist, nearest = clouds[b][i];
      }
      EXPECT_NEAR(h[b][q].item<double>(), best, 1e-6);
      EXPECT_TRUE(torch::allclose(gradient[b][q], (x[b][q] - nearest) / best, 1e-5, 1e-6));
    }
  }
  // A query on a cloud point: distance 0 and a zero gradient (no direction), not NaN.
  auto [h0, g0] = cloud_distance(clouds.narrow(1, 0, 1), clouds);
  EXPECT_EQ(h0.abs().max().item<double>(), 0.0);
  EXPECT_EQ(g0.abs().max().item<double>(), 0.0);
}

// The near samples' target: the signed distance to the nearest cloud point's tangent plane,
// against a brute force on awkward sizes; on a dense sphere cloud with outward normals it is the
// sphere's signed distance near the surface (outside positive, inside negative); without normals
// it is the unsigned distance.
TEST(CloudPlaneDistance, IsTheNearestPointsTangentPlaneDistance) {
  torch::manual_seed(4);
  const torch::Tensor clouds = torch::randn({2, 41, 3});
  const torch::Tensor normals = torch::nn::functional::normalize(
      torch::randn({2, 41, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const torch::Tensor x = torch::randn({2, 13, 3});
  const torch::Tensor s = cloud_plane_distance(x, clouds, normals);
  const torch::Tensor u = cloud_plane_distance(x, clouds, torch::Tensor());
  ASSERT_EQ(s.sizes(), (std::vector<std::int64_t>{2, 13}));
  for (int b = 0; b < 2; ++b) {
    for (int q = 0; q < 13; ++q) {
      double best = 1e30;
      int nearest = -1;
      for (int i = 0; i < 41; ++i) {
        const double dist = (x[b][q] - clouds[b][i]).norm().item<double>();
        if (dist < best) best = dist, nearest = i;
      }
      EXPECT_NEAR(u[b][q].item<double>(), best, 1e-6);
      EXPECT_NEAR(s[b][q].item<double>(),
                  ((x[b][q] - clouds[b][nearest]) * normals[b][nearest]).sum().item<double>(),
                  1e-5);
    }
  }
  // A sphere of radius 0.5 sampled densely (a Fibonacci lattice), outward normals.
  const int n = 4000;
  const torch::Tensor i = torch::arange(n, torch::kFloat) + 0.5f;
  const torch::Tensor polar = torch::acos(1 - 2 * i / n);
  const torch::Tensor azimuth = i * float(std::acos(-1.0) * (3.0 - std::sqrt(5.0)));
  const torch::Tensor unit =
      torch::stack({torch::sin(polar) * torch::cos(azimuth),
                    torch::sin(polar) * torch::sin(azimuth), torch::cos(polar)},
                   1)
          .unsqueeze(0);
  const torch::Tensor direction = torch::nn::functional::normalize(
      torch::randn({1, 200, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const torch::Tensor radius = 0.5 + 0.04 * (torch::rand({1, 200}) * 2 - 1);
  const torch::Tensor near = direction * radius.unsqueeze(2);
  const torch::Tensor sphere = cloud_plane_distance(near, 0.5 * unit, unit);
  EXPECT_LT((sphere - (radius - 0.5)).abs().max().item<double>(), 2e-3);
}
// SALD's loss is sign agnostic: g = +-h (h the cloud's own distance) has zero loss, and a
// sphere's signed distance, its negation and its absolute value score alike and near zero away
// from the surface, where the cloud's distance is the sphere's; twice the distance does not.
TEST(SaldLoss, PlusMinusTheDistanceHasZeroLossAndSignsScoreAlike) {
  torch::manual_seed(4);
  const double r = 0.6;
  auto [p, n] = sphere_cloud(4000, r, 0.0);
  // Samples 0.15-0.4 off the sphere (the cloud's points are ~0.03 apart), inside and outside.
  const torch::Tensor u = torch::nn::functional::normalize(
      torch::randn({1, 400, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const torch::Tensor radius = torch::cat(
      {0.75 + 0.25 * torch::rand({1, 200, 1}), 0.2 + 0.25 * torch::rand({1, 200, 1})}, 1);
  const torch::Tensor x = (radius * u).requires_grad_(true);
  auto [h, grad_h] = cloud_distance(x, p);
  const auto loss = [&](const torch::Tensor& g) {
    return sald_loss(g, spatial_gradient(g, x), h, grad_h, 1.0);
  };
  const torch::Tensor own = (x.unsqueeze(2) - p.unsqueeze(1)).norm(2, 3).amin(2);  // h itself
  EXPECT_LT(loss(own).total.item<double>(), 1e-6);
  EXPECT_LT(loss(-own).total.item<double>(), 1e-6);
  const torch::Tensor sdf = x.norm(2, 2) - r;
  const ImplicitLossTerms terms = loss(sdf);
  EXPECT_LT(terms.surface.item<double>(), 5e-3);
  EXPECT_LT(terms.eikonal.item<double>(), 0.2);
  EXPECT_NEAR(loss(-sdf).total.item<double>(), terms.total.item<double>(), 1e-9);
  EXPECT_NEAR(loss(sdf.abs()).total.item<double>(), terms.total.item<double>(), 1e-9);
  const ImplicitLossTerms wrong = loss(2 * sdf);
  EXPECT_GT(wrong.surface.item<double>(), 0.1);
  EXPECT_GT(wrong.eikonal.item<double>(), 1.0);
  EXPECT_EQ(terms.normal.item<double>(), 0.0);
  // The weight scales the derivative term only.
  const ImplicitLossTerms half = sald_loss(sdf, spatial_gradient(sdf, x), h, grad_h, 0.5);
  EXPECT_NEAR(half.total.item<double>(),
              terms.surface.item<double>() + 0.5 * terms.eikonal.item<double>(), 1e-7);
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
