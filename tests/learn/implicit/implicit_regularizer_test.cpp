// Stage II's regularizer for implicit decoders (issue 19; appendix "Details of GenCorres"): the
// constraint solve's displacement moves the surface onto the neighbouring level set to first
// order (checked by evaluating g), l_reg is the mesh path's normalized (or ARAPReg) regularizer
// of that Jacobian, and its gradient through the KKT solve matches finite differences.
#include "learn/implicit/implicit_regularizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/core/random_shapes.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/make_backend.h"
#include "learn/common/tensor_convert.h"
#include "learn/implicit/implicit_mesh.h"
#include "learn/mesh/arap_regularizer.h"

namespace arapd::learn {
namespace {

// A decoder whose surface depends on z: geometric initialization (a sphere of radius 0.5) with
// random latent columns in the first layer, in double precision.
ImplicitDecoder latent_decoder(int latent_dim, int width, int layers, int skip,
                               std::uint64_t seed) {
  torch::manual_seed(seed);
  ImplicitDecoderOptions o;
  o.latent_dim = latent_dim;
  o.width = width;
  o.layers = layers;
  o.skip = skip;
  o.init_radius = 0.5;
  ImplicitDecoder decoder(o);
  {
    torch::NoGradGuard no_grad;
    for (auto& p : decoder->named_parameters())
      if (p.key() == "hidden0.weight")
        p.value().narrow(1, 3, latent_dim).normal_(0.0, 0.5 / std::sqrt(double(width)));
  }
  decoder->to(torch::kDouble);
  return decoder;
}

// A smoothly deformed sphere of radius ~0.5 (near the decoders' surfaces), no rigid symmetry.
geometry::TriMesh deformed_sphere(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  geometry::TriMesh mesh = geometry::icosphere(2);
  mesh.V = 0.5 * geometry::smooth_deform(mesh.V, rng, 0.2, 5, false);
  return mesh;
}

torch::Tensor values(ImplicitDecoder& decoder, const torch::Tensor& x, const torch::Tensor& z) {
  torch::NoGradGuard no_grad;
  return decoder->forward(x.unsqueeze(0), z.unsqueeze(0)).squeeze(0);
}

TEST(ImplicitRegularizer, DisplacementReachesTheNeighbouringLevelSetToFirstOrder) {
  ImplicitDecoder decoder = latent_decoder(4, 64, 3, 0, 3);
  const torch::Tensor z = 0.5 * torch::randn({4}, torch::kDouble);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  ImplicitMeshOptions mesh_options;
  mesh_options.grid.coarse = 9;
  mesh_options.grid.levels = 2;  // 33^3
  const ImplicitMesh m = mesh_implicit(decoder, z, *backend, mesh_options);
  ASSERT_TRUE(m.is_sphere_like()) << m.components << " components, closed " << m.closed
                                  << ", empty " << m.empty;
  torch::Tensor v = torch::randn({4, 1}, torch::kDouble);
  v = v / v.norm();
  const ImplicitRegularizer r = implicit_regularizer(decoder, m.mesh, z, v, 1e-10);
  ASSERT_TRUE(r.ok) << r.problem;
  const torch::Tensor p =
      torch::from_blob(const_cast<double*>(m.mesh.V.data()), {m.mesh.V.rows(), 3}, torch::kDouble)
          .clone();
  Eigen::MatrixXd d = r.jacobian;  // 3n x 1, vertex-major = row-major n x 3
  const torch::Tensor D = torch::from_blob(d.data(), {m.mesh.V.rows(), 3}, torch::kDouble).clone();
  const torch::Tensor g0 = values(decoder, p, z);
  const auto rms = [](const torch::Tensor& t) {
    return t.square().mean().sqrt().item<double>();
  };
  double previous = 0;
  for (const double t : {0.02, 0.01, 0.005}) {
    const torch::Tensor zt = z + t * v.squeeze(1);
    // Staying put changes g by O(t); following d changes it by O(t^2).
    const double fixed = rms(values(decoder, p, zt) - g0);
    const double moved = rms(values(decoder, p + t * D, zt) - g0);
    EXPECT_LT(moved, 0.05 * fixed) << "t = " << t;
    if (previous > 0) {
      EXPECT_GT(previous / moved, 3.0) << "not second order at t = " << t;
    }
    previous = moved;
  }
}

TEST(ImplicitRegularizer, IsTheMeshPathsRegularizerOfItsJacobian) {
  ImplicitDecoder decoder = latent_decoder(5, 32, 2, 1, 4);
  const geometry::TriMesh mesh = deformed_sphere(5);
  const torch::Tensor z = torch::randn({5}, torch::kDouble);
  const torch::Tensor directions = torch::randn({5, 3}, torch::kDouble);
  const ImplicitRegularizer r = implicit_regularizer(decoder, mesh, z, directions, 1e-3);
  ASSERT_TRUE(r.ok) << r.problem;
  const auto n = static_cast<geometry::Index>(mesh.V.rows());
  const torch::Tensor p = matrix_to_tensor_like(mesh.V, z);
  const torch::Tensor Jt = matrix_to_tensor_like(r.jacobian, z);
  const double delta = 1e-3 * Jt.square().sum().item<double>() / 3.0;
  const torch::Tensor edges =
      directed_edges(geometry::adjacency(mesh.F, n), torch::Device(torch::kCPU));
  const double expected = normalized_arap_regularizer(p, Jt, edges, delta).item<double>();
  EXPECT_GT(r.value, 0.0);
  EXPECT_NEAR(r.value, expected, 1e-8 * expected);
}

class ImplicitRegularizerForms : public ::testing::TestWithParam<ImplicitRegularizerForm> {};

TEST(ImplicitRegularizer, ArapRegFormIsTheMeshPathsArapRegOfItsJacobian) {
  ImplicitDecoder decoder = latent_decoder(5, 32, 2, 1, 9);
  const geometry::TriMesh mesh = deformed_sphere(10);
  const torch::Tensor z = torch::randn({5}, torch::kDouble);
  const torch::Tensor directions = torch::randn({5, 3}, torch::kDouble);
  const ImplicitRegularizer r = implicit_regularizer(decoder, mesh, z, directions, 0.0, 0.0,
                                                     ImplicitRegularizerForm::kArapReg);
  ASSERT_TRUE(r.ok) << r.problem;
  const auto n = static_cast<geometry::Index>(mesh.V.rows());
  const torch::Tensor p = matrix_to_tensor_like(mesh.V, z);
  const torch::Tensor Jt = matrix_to_tensor_like(r.jacobian, z);
  const torch::Tensor edges =
      directed_edges(geometry::adjacency(mesh.F, n), torch::Device(torch::kCPU));
  const double expected = arapreg_regularizer(p, Jt, edges).item<double>();
  EXPECT_GT(r.value, 0.0);
  EXPECT_NEAR(r.value, expected, 1e-8 * expected);
}

TEST_P(ImplicitRegularizerForms, GradientThroughTheKktSolveMatchesFiniteDifferences) {
  const ImplicitRegularizerForm form = GetParam();
  ImplicitDecoder decoder = latent_decoder(3, 16, 2, 1, 6);
  // Any fixed mesh will do (l_reg is a function of the weights at fixed m).
  const geometry::TriMesh mesh = deformed_sphere(7);
  const torch::Tensor z = torch::randn({3}, torch::kDouble);
  const torch::Tensor directions = torch::randn({3, 2}, torch::kDouble);
  const double delta = 1e-3;
  decoder->zero_grad();
  const ImplicitRegularizer r =
      implicit_regularizer(decoder, mesh, z, directions, delta, 1.0, form);
  ASSERT_TRUE(r.ok) << r.problem;
  int checked = 0;
  for (auto& named : decoder->named_parameters()) {
    torch::Tensor w = named.value();
    // l_reg sees g only through its derivatives: no gradient reaches the output bias.
    const torch::Tensor grad =
        w.grad().defined() ? w.grad().view({-1}) : torch::zeros({w.numel()}, w.options());
    const torch::Tensor flat = w.view({-1});
    for (const std::int64_t i : {std::int64_t(0), flat.numel() / 2, flat.numel() - 1}) {
      const double h = 1e-6, original = flat[i].item<double>();
      torch::NoGradGuard no_grad;
      flat[i] = original + h;
      const double up = implicit_regularizer(decoder, mesh, z, directions, delta, 0, form).value;
      flat[i] = original - h;
      const double down = implicit_regularizer(decoder, mesh, z, directions, delta, 0, form).value;
      flat[i] = original;
      const double fd = (up - down) / (2 * h), analytic = grad[i].item<double>();
      EXPECT_NEAR(analytic, fd, 1e-5 * (1.0 + std::abs(fd))) << named.key() << "[" << i << "]";
      ++checked;
    }
  }
  EXPECT_GE(checked, 12);
}

INSTANTIATE_TEST_SUITE_P(BothForms, ImplicitRegularizerForms,
                         ::testing::Values(ImplicitRegularizerForm::kNormalized,
                                           ImplicitRegularizerForm::kArapReg));

TEST(ImplicitRegularizer, AnEmptyMeshIsSkippedNotSolved) {
  ImplicitDecoder decoder = latent_decoder(3, 16, 2, 1, 8);
  decoder->zero_grad();
  const ImplicitRegularizer r =
      implicit_regularizer(decoder, geometry::TriMesh{}, torch::zeros({3}, torch::kDouble),
                           torch::eye(3, torch::kDouble), 1e-3, 1.0);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.problem.find("empty"), std::string::npos);
  for (const auto& p : decoder->parameters()) EXPECT_FALSE(p.grad().defined());
}

}  // namespace
}  // namespace arapd::learn
