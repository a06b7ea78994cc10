// Stage III's score for implicit generators (issue 19; paper section "Stage III", "Implicit
// generative model"): GenCorres' path carries a mesh onto another code's surface, a code scored
// against itself scores a fraction of a grid cell, and the genus gate gives +infinity (w = 0) to a
// synthetic shape that is not one closed genus-0 component.
#include "learn/implicit/implicit_scoring.h"

#include <gtest/gtest.h>

#include <cmath>

#include "gpu/make_backend.h"
#include "learn/stages/scoring.h"

namespace arapd::learn {
namespace {

// A decoder whose surface depends on z (as implicit_regularizer_test's), in float as training.
ImplicitDecoder latent_decoder(std::uint64_t seed) {
  torch::manual_seed(seed);
  ImplicitDecoderOptions o;
  o.latent_dim = 4;
  o.width = 64;
  o.layers = 3;
  o.skip = 0;
  o.init_radius = 0.5;
  ImplicitDecoder decoder(o);
  torch::NoGradGuard no_grad;
  for (auto& p : decoder->named_parameters()) {
    if (p.key() != "hidden0.weight") continue;
    p.value().narrow(1, 3, 4).normal_(0.0, 0.5 / 8.0);
    // A triaxial ellipsoid-like surface: no rigid symmetry a displacement could slide along.
    p.value().narrow(1, 0, 1).mul_(1.6);
    p.value().narrow(1, 1, 1).mul_(1.25);
  }
  return decoder;
}

ImplicitMeshOptions grid_33() {
  ImplicitMeshOptions o;
  o.grid.coarse = 9;
  o.grid.levels = 2;
  return o;
}

double rms_value(ImplicitDecoder& decoder, const geometry::MatrixX3d& V, const torch::Tensor& z) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x =
      torch::from_blob(const_cast<double*>(V.data()), {1, V.rows(), 3}, torch::kDouble)
          .to(torch::kFloat);
  return decoder->forward(x, z.unsqueeze(0)).square().mean().sqrt().item<double>();
}

TEST(ImplicitScoring, TheCarriedMeshLiesOnTheTargetSurface) {
  ImplicitDecoder decoder = latent_decoder(1);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  const torch::Tensor from = 0.5 * torch::randn({4}), to = from + 0.3 * torch::randn({4});
  const ImplicitMesh source = mesh_implicit(decoder, from, *backend, grid_33());
  ASSERT_TRUE(source.is_sphere_like())
      << source.components << " components, empty " << source.empty;
  const double before = rms_value(decoder, source.mesh.V, to);
  const CarriedMesh carried = carry_mesh(decoder, source.mesh, from, to, 10);
  ASSERT_TRUE(carried.ok()) << carried.problem;
  EXPECT_EQ(carried.mesh.F, source.mesh.F);
  // The source is off the target's level set by `before`; the carried copy is on it up to the
  // Newton step's second-order error.
  EXPECT_GT(before, 0.01);
  EXPECT_LT(rms_value(decoder, carried.mesh.V, to), 0.02 * before);
  EXPECT_GT((carried.mesh.V - source.mesh.V).norm(), 0.0);
}

TEST(ImplicitScoring, ACodeAgainstItselfScoresLittleAFartherCodeMore) {
  ImplicitDecoder decoder = latent_decoder(2);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  const torch::Tensor z = 0.5 * torch::randn({4}), v = 0.5 * torch::randn({4});
  const ImplicitMesh source = mesh_implicit(decoder, z, *backend, grid_33());
  ASSERT_TRUE(source.is_sphere_like())
      << source.components << " components, empty " << source.empty;
  const geometry::RDeformOptions options;
  std::string problem;
  const double self =
      gated_implicit_score(*backend, decoder, source, z, source, z, options, 10, &problem);
  EXPECT_TRUE(problem.empty()) << problem;
  // Not exactly 0: the carried copy is projected onto g = 0, the marching-cubes vertices lie off
  // it by their interpolation error, a fraction of a grid cell (2 / 32 here).
  const double cell = 2.0 / 32.0;
  EXPECT_LT(self, 0.2 * cell);
  const torch::Tensor far = z + 2.0 * v;
  const ImplicitMesh target = mesh_implicit(decoder, far, *backend, grid_33());
  ASSERT_TRUE(target.is_sphere_like());
  const double score =
      gated_implicit_score(*backend, decoder, source, z, target, far, options, 10, &problem);
  EXPECT_TRUE(problem.empty()) << problem;
  EXPECT_TRUE(std::isfinite(score));
  EXPECT_GT(score, 3 * self);
}

TEST(ImplicitScoring, TheGenusGateGivesZeroWeight) {
  ImplicitDecoder decoder = latent_decoder(3);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  const torch::Tensor z = 0.5 * torch::randn({4});
  const ImplicitMesh source = mesh_implicit(decoder, z, *backend, grid_33());
  ASSERT_TRUE(source.is_sphere_like())
      << source.components << " components, empty " << source.empty;
  // The same surface reported with a handle, as two components, open, and empty.
  ImplicitMesh handle = source, two = source, open = source;
  handle.genus = {1};
  two.components = 2;
  two.genus = {0, 0};
  open.closed = false;
  open.genus = {-1};
  std::string problem = "stale";
  for (const ImplicitMesh* target : {&handle, &two, &open}) {
    const double score = gated_implicit_score(*backend, decoder, source, z, *target, z,
                                              geometry::RDeformOptions{}, 10, &problem);
    EXPECT_EQ(score, std::numeric_limits<double>::infinity());
    EXPECT_TRUE(problem.empty()) << "the gate is a verdict, not a failure: " << problem;
    EXPECT_EQ(score_weights({static_cast<float>(score)}, 0.01).item<float>(), 0.0f);
  }
  EXPECT_EQ(gated_implicit_score(*backend, decoder, source, z, ImplicitMesh{}, z,
                                 geometry::RDeformOptions{}, 10, &problem),
            std::numeric_limits<double>::infinity());
  // An empty source cannot be carried: +infinity with the reason.
  EXPECT_EQ(gated_implicit_score(*backend, decoder, ImplicitMesh{}, z, source, z,
                                 geometry::RDeformOptions{}, 10, &problem),
            std::numeric_limits<double>::infinity());
  EXPECT_NE(problem.find("empty"), std::string::npos) << problem;
}

}  // namespace
}  // namespace arapd::learn
