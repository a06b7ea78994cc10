// Benchmarks of the implicit path's decoder (family "implicit"; issue 18): g(x, z) evaluations
// per second under NoGrad (what meshing a code costs) at the paper's size (GenCorres: 8 layers
// of 512, skip at 4) and a demo size (6 of 256), at 1 and 2 threads; and meshing one code at an
// effective 129^3 grid (coarse to fine, geometry/kernels/coarse_to_fine_grid.h) with marching
// cubes on the bench's backend. The decoders are untrained (SAL geometric initialization, a
// sphere of radius 0.5 in [-1, 1]^3): a trained body surface has a similar area, so a similar
// number of refined cells. max_abs_err: for meshing, the largest |g| of the mesh vertices
// evaluated again (how far marching cubes' linear interpolation sits from the zero level set).
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "bench.h"
#include "geometry/core/simd_level.h"
#include "learn/implicit/implicit_decoder.h"
#include "learn/implicit/implicit_mesh.h"

namespace arapd::bench {
namespace {

struct Size {
  const char* name;
  int width, layers, skip;
};

void bench_implicit(Bench& bench) {
  const int restore_threads = omp_get_max_threads();
  const int latent = 64;
  std::vector<Size> sizes = {{"demo 6x256", 256, 6, 3}};
  if (!bench.quick()) sizes.push_back({"paper 8x512", 512, 8, 4});
  for (const Size& size : sizes) {
    learn::ImplicitDecoderOptions options;
    options.latent_dim = latent;
    options.width = size.width;
    options.layers = size.layers;
    options.skip = size.skip;
    options.init_radius = 0.5;
    torch::manual_seed(0);
    learn::ImplicitDecoder decoder(options);
    decoder->eval();
    const torch::Tensor z = torch::randn({latent});
    for (const int threads : {1, 2}) {
      if (threads > std::max(restore_threads, 1)) continue;
      torch::set_num_threads(threads);
      omp_set_num_threads(threads);
      const std::int64_t points = 65536;
      const torch::Tensor x = torch::rand({1, points, 3}) * 2 - 1;
      const double t = bench.time(
          [&] {
            torch::NoGradGuard no_grad;
            decoder->forward(x, z.unsqueeze(0));
          },
          3);
      bench.add("implicit_decode", std::string(size.name) + " threads=" + std::to_string(threads),
                t, double(points), "points/s", 0.0,
                "LibTorch forward under NoGrad, batches of 65536");

      // The fused CPU forward (learn/implicit/implicit_decoder_kernels.h) on the same points; its
      // error column: the largest difference from LibTorch's values.
      const learn::PackedDecoder packed = decoder->pack(z);
      const torch::Tensor xd = x.squeeze(0).to(torch::kDouble).contiguous();
      std::vector<float> fused(static_cast<std::size_t>(points));
      const double t_fused = bench.time(
          [&] {
            learn::implicit_decoder_forward(packed, xd.data_ptr<double>(), points, 3, fused.data());
          },
          3);
      double fused_error = 0;
      {
        torch::NoGradGuard no_grad;
        const torch::Tensor ref = decoder->forward(x, z.unsqueeze(0)).squeeze(0);
        fused_error = (torch::from_blob(fused.data(), {points}, torch::kFloat) - ref)
                          .abs()
                          .max()
                          .item<double>();
      }
      bench.add("implicit_decode",
                std::string(size.name) + " fused threads=" + std::to_string(threads), t_fused,
                double(points), "points/s", fused_error,
                std::string("fused CPU forward, ISA path ") +
                    geometry::simd_level_name(geometry::best_simd_level()) +
                    "; error: max |fused - LibTorch|");

      for (const bool use_fused : {true, false}) {
        learn::ImplicitMeshOptions mesh_options;  // 17 coarse, 3 halvings: 129^3
        mesh_options.fused = use_fused;
        mesh_options.threads = threads;
        learn::ImplicitMesh mesh;
        const double t_mesh = bench.time(
            [&] { mesh = learn::mesh_implicit(decoder, z, bench.backend(), mesh_options); }, 1);
        double worst = 0;
        if (!mesh.empty) {
          torch::NoGradGuard no_grad;
          const torch::Tensor v =
              torch::from_blob(mesh.mesh.V.data(), {mesh.mesh.V.rows(), 3}, torch::kDouble)
                  .to(torch::kFloat)
                  .unsqueeze(0);
          worst = decoder->forward(v, z.unsqueeze(0)).abs().max().item<double>();
        }
        char note[200];
        std::snprintf(note, sizeof note,
                      "%lld of %lld grid samples evaluated (%.1f%%), %lld faces, %d component(s), "
                      "genus %d; grid %.3f s, marching cubes %.3f s on %s",
                      (long long)mesh.evaluations, (long long)mesh.dense_samples,
                      100.0 * double(mesh.evaluations) / double(mesh.dense_samples),
                      (long long)mesh.mesh.F.rows(), mesh.components,
                      mesh.genus.empty() ? -1 : mesh.genus[0], mesh.grid_seconds,
                      mesh.marching_seconds, bench.backend_name().c_str());
        bench.add("implicit_mesh",
                  std::string(size.name) + (use_fused ? " fused" : " LibTorch") +
                      " 129^3 threads=" + std::to_string(threads),
                  t_mesh, 1.0, "meshes/s", worst, note);
      }
    }
  }
  torch::set_num_threads(restore_threads);
  omp_set_num_threads(restore_threads);
}

}  // namespace

ARAPD_REGISTER_BENCH("implicit", bench_implicit);

}  // namespace arapd::bench
