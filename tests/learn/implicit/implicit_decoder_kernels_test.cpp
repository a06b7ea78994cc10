// The fused CPU forward of the implicit decoder (learn/implicit/implicit_decoder_kernels.h)
// against LibTorch's forward on random decoders of awkward sizes (widths not a multiple of 4, a
// skip layer or none), random codes and points near and far from the surface (Softplus on both
// tails), on every instruction set this CPU runs; and meshing with it equals meshing with
// LibTorch's forward.
#include "learn/implicit/implicit_decoder_kernels.h"

#include <gtest/gtest.h>

#include "geometry/core/simd_level.h"
#include "gpu/make_backend.h"
#include "learn/implicit/implicit_decoder.h"
#include "learn/implicit/implicit_mesh.h"

namespace arapd::learn {
namespace {

using geometry::SimdLevel;

std::vector<SimdLevel> levels_here() {
  std::vector<SimdLevel> out = {SimdLevel::kDefault};
  if (geometry::hardware_simd_level() >= SimdLevel::kAvx2) out.push_back(SimdLevel::kAvx2);
  if (geometry::hardware_simd_level() >= SimdLevel::kAvx512) out.push_back(SimdLevel::kAvx512);
  return out;
}

TEST(ImplicitDecoderKernels, FusedForwardEqualsLibTorch) {
  torch::manual_seed(4);
  struct Size {
    int latent, width, layers, skip;
  };
  for (const Size size : {Size{5, 37, 4, 2}, Size{8, 16, 3, 0}, Size{3, 64, 6, 3}}) {
    ImplicitDecoderOptions o;
    o.latent_dim = size.latent;
    o.width = size.width;
    o.layers = size.layers;
    o.skip = size.skip;
    o.init_radius = 0.6;
    o.init_centre = {0.1, -0.2, 0.05};
    ImplicitDecoder decoder(o);
    {
      // Away from the geometric initialization, so every weight matters.
      torch::NoGradGuard no_grad;
      for (auto& p : decoder->parameters()) p.add_(0.05 * torch::randn_like(p));
    }
    const torch::Tensor z = torch::randn({size.latent});
    // 1003 points: most within the box, some far (large |pre|: Softplus' linear and zero tails).
    torch::Tensor x = torch::rand({1003, 3}, torch::kDouble) * 2.0 - 1.0;
    x.narrow(0, 0, 50).mul_(20.0);
    const torch::Tensor reference =
        decoder->forward(x.to(torch::kFloat).unsqueeze(0), z.unsqueeze(0)).squeeze(0).detach();
    const PackedDecoder packed = decoder->pack(z);
    const double scale = 1.0 + reference.abs().max().item<double>();
    for (const SimdLevel level : levels_here()) {
      std::vector<float> values(1003);
      implicit_decoder_forward(packed, x.data_ptr<double>(), 1003, 3, values.data(), level);
      const torch::Tensor fused = torch::from_blob(values.data(), {1003}, torch::kFloat);
      EXPECT_LT((fused - reference).abs().max().item<double>(), 2e-5 * scale)
          << geometry::simd_level_name(level) << " width " << size.width;
    }
  }
}

TEST(ImplicitDecoderKernels, ValuesDoNotDependOnTheThreadCount) {
  torch::manual_seed(6);
  ImplicitDecoderOptions o;
  o.latent_dim = 6;
  o.width = 40;
  o.layers = 5;
  o.skip = 2;
  ImplicitDecoder decoder(o);
  const PackedDecoder packed = decoder->pack(torch::randn({6}));
  // Enough points for the parallel path (>= 64 blocks on every ISA), not a multiple of a block.
  const std::int64_t n = 64 * 16 * 4 + 13;
  const torch::Tensor x = torch::rand({n, 3}, torch::kDouble) * 2.0 - 1.0;
  for (const SimdLevel level : levels_here()) {
    std::vector<float> one(n), many(n);
    implicit_decoder_forward(packed, x.data_ptr<double>(), n, 3, one.data(), level, 1);
    for (const int threads : {2, 3}) {
      implicit_decoder_forward(packed, x.data_ptr<double>(), n, 3, many.data(), level, threads);
      EXPECT_EQ(one, many) << geometry::simd_level_name(level) << ", " << threads << " threads";
    }
  }
}

TEST(ImplicitDecoderKernels, MeshingWithTheFusedForwardEqualsLibTorchs) {
  torch::manual_seed(2);
  ImplicitDecoderOptions o;
  o.latent_dim = 4;
  o.width = 32;
  o.layers = 4;
  o.skip = 2;
  o.init_radius = 0.5;
  ImplicitDecoder decoder(o);
  const torch::Tensor z = torch::randn({4});
  const std::unique_ptr<gpu::Backend> cpu = gpu::make_backend(gpu::BackendKind::kCpu);
  ImplicitMeshOptions fused, reference;
  fused.grid.coarse = reference.grid.coarse = 9;
  fused.grid.levels = reference.grid.levels = 2;
  reference.fused = false;
  const ImplicitMesh a = mesh_implicit(decoder, z, *cpu, fused);
  const ImplicitMesh b = mesh_implicit(decoder, z, *cpu, reference);
  ASSERT_GT(a.mesh.F.rows(), 0);
  EXPECT_EQ(a.mesh.F.rows(), b.mesh.F.rows());
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_TRUE(a.is_sphere_like());
  ASSERT_EQ(a.mesh.V.rows(), b.mesh.V.rows());
  EXPECT_LT((a.mesh.V - b.mesh.V).cwiseAbs().maxCoeff(), 1e-4);
}

}  // namespace
}  // namespace arapd::learn
