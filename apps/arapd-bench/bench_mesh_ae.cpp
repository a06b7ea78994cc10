// Benchmark of the mesh autoencoder (family "mesh_ae", CPU): the Stage I step (forward, L1 loss,
// backward, Adam) and decode-only throughput (what bounds Stage II's finite-difference Jacobians
// and Stage III's scoring), for the demo architecture (configs/demo.toml: channels
// [16, 16, 16, 32], pooling [4, 4, 4, 4], cheb_k 6, latent 32), batch 16, on built-in human
// shapes of ~1500 and ~6890 vertices, for both kernels (autoencoder.kernel) at 1 and 2 threads
// (1 only under --threads 1).
// The peer is /work/shared/bench/peers_train.py (the same network in PyTorch).
//
// Row mesh_ae_score: Stage III's scoring of 256 latent codes (decode in batches of 64, latent
// neighbours among the 16 shapes' codes, rigid fits and the 80th percentile of the residuals on
// the bench's kernel backend), as learn/stages/alternation.cpp's score_codes runs it; the codes
// are the shapes' own plus noise of the codes' spread.
//
// Error (fused rows): against the reference kernel with the same weights and batch, the largest
// parameter-gradient difference over the largest gradient entry (train), and the largest
// decoded-vertex difference in metres (decode).
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "bench.h"
#include "geometry/body/body_family.h"
#include "geometry/mesh/adjacency.h"
#include "learn/common/tensor_convert.h"
#include "learn/common/torch_threads.h"
#include "learn/mesh/mesh_autoencoder.h"
#include "learn/mesh/mesh_hierarchy.h"
#include "learn/stages/scoring.h"

namespace arapd::bench {
namespace {

using learn::AutoencoderKernel;

learn::AutoencoderConfig demo_architecture(AutoencoderKernel kernel) {
  learn::AutoencoderConfig c;
  c.architecture = learn::AutoencoderArchitecture::kChebyshev;
  c.latent_dim = 32;
  c.channels = {16, 16, 16, 32};
  c.pooling = {4, 4, 4, 4};
  c.cheb_k = 6;
  c.loss = learn::ReconstructionLoss::kL1;
  c.kernel = kernel;
  return c;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::vector<torch::Tensor> gradients(learn::MeshAutoencoder& ae, const torch::Tensor& batch) {
  ae->zero_grad();
  learn::reconstruction_loss(ae->forward(batch), batch, learn::ReconstructionLoss::kL1)
      .mean()
      .backward();
  std::vector<torch::Tensor> g;
  for (const auto& p : ae->parameters()) g.push_back(p.grad().clone());
  return g;
}

void bench_mesh_ae(Bench& bench) {
  learn::keep_freed_memory();  // as every training run does (set_torch_threads)
  const int restore_threads = omp_get_max_threads();
  const std::int64_t batch_size = 16;
  std::vector<geometry::Index> sizes = {1500};
  if (!bench.quick()) sizes.push_back(6890);
  for (const geometry::Index vertices : sizes) {
    geometry::BodyFamilyOptions options;
    options.count = batch_size;
    options.vertices = vertices;
    options.seed = 0;
    const geometry::ShapeCollection data = geometry::make_body_family(options);
    std::vector<std::int64_t> all(data.shapes.num_shapes);
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::int64_t>(i);
    const torch::Tensor shapes = learn::to_tensor(data.shapes, all, torch::kCPU);
    const auto [mean, std] = learn::vertex_statistics(shapes);
    const std::vector<int> pooling = demo_architecture(AutoencoderKernel::kFused).pooling;
    const learn::MeshHierarchy hierarchy = learn::build_mesh_hierarchy(data.template_mesh, pooling);
    const std::int64_t n = hierarchy.num_vertices(0);
    const geometry::Adjacency adjacency =
        geometry::adjacency(data.template_mesh.F, data.template_mesh.V.rows());

    // Same seed, same parameters: the two kernels' gradients and decodings are comparable.
    auto make = [&](AutoencoderKernel kernel) {
      torch::manual_seed(0);
      return learn::MeshAutoencoder(demo_architecture(kernel), hierarchy, mean, std, torch::kCPU);
    };
    double grad_err = 0, decode_err = 0;
    {
      learn::MeshAutoencoder fused = make(AutoencoderKernel::kFused);
      learn::MeshAutoencoder reference = make(AutoencoderKernel::kReference);
      const auto gf = gradients(fused, shapes), gr = gradients(reference, shapes);
      double scale = 0;
      for (std::size_t i = 0; i < gf.size(); ++i) {
        grad_err = std::max(grad_err, (gf[i] - gr[i]).abs().max().item<double>());
        scale = std::max(scale, gr[i].abs().max().item<double>());
      }
      grad_err /= std::max(scale, 1e-30);
      torch::NoGradGuard no_grad;
      const torch::Tensor z = reference->encode(shapes);
      decode_err = (fused->decode(z) - reference->decode(z)).abs().max().item<double>();
    }

    for (const AutoencoderKernel kernel :
         {AutoencoderKernel::kFused, AutoencoderKernel::kReference}) {
      const char* kernel_name = kernel == AutoencoderKernel::kFused ? "fused" : "reference";
      for (const int threads : {1, 2}) {
        if (threads > std::max(restore_threads, 1)) continue;
        torch::set_num_threads(threads);
        omp_set_num_threads(threads);
        learn::MeshAutoencoder ae = make(kernel);
        torch::optim::Adam adam(ae->parameters(), torch::optim::AdamOptions(1e-3));
        std::vector<double> forward_s, backward_s, adam_s;
        using clock = std::chrono::steady_clock;
        auto seconds = [](clock::time_point a, clock::time_point b) {
          return std::chrono::duration<double>(b - a).count();
        };
        const double step = bench.time(
            [&] {
              const auto t0 = clock::now();
              adam.zero_grad();
              const torch::Tensor loss = learn::reconstruction_loss(ae->forward(shapes), shapes,
                                                                    learn::ReconstructionLoss::kL1)
                                             .mean();
              const auto t1 = clock::now();
              loss.backward();
              const auto t2 = clock::now();
              adam.step();
              const auto t3 = clock::now();
              forward_s.push_back(seconds(t0, t1));
              backward_s.push_back(seconds(t1, t2));
              adam_s.push_back(seconds(t2, t3));
            },
            10);
        const std::string size = "n=" + std::to_string(n) + " B=" + std::to_string(batch_size) +
                                 " " + kernel_name + " " + std::to_string(threads) + "t";
        char note[160];
        std::snprintf(note, sizeof note,
                      "forward+loss %.2f ms, backward %.2f ms, zero_grad+adam %.2f ms; err: "
                      "gradients vs reference, relative",
                      1e3 * median(forward_s), 1e3 * median(backward_s), 1e3 * median(adam_s));
        bench.add("mesh_ae_train", size, step, double(batch_size), "shapes/s",
                  kernel == AutoencoderKernel::kFused ? grad_err : 0.0, note);

        torch::NoGradGuard no_grad;
        const torch::Tensor z = ae->encode(shapes);
        const double decode = bench.time([&] { ae->decode(z); }, 20);
        bench.add("mesh_ae_decode", size, decode, double(batch_size), "shapes/s",
                  kernel == AutoencoderKernel::kFused ? decode_err : 0.0,
                  "no autograd; err: decoded vertices vs reference, metres");

        const std::int64_t scored = 256, chunk = 64;
        torch::manual_seed(1);
        const torch::Tensor codes =
            z.repeat({scored / batch_size, 1}) + z.std() * torch::randn({scored, z.size(1)});
        double score_sum = 0;
        const double score = bench.time(
            [&] {
              std::vector<torch::Tensor> parts;
              for (std::int64_t b = 0; b < scored; b += chunk)
                parts.push_back(ae->decode(codes.narrow(0, b, chunk)));
              const auto closest = learn::latent_neighbours(codes, z, 1, false);
              const std::vector<float> r = learn::deformation_scores(
                  bench.backend(), torch::cat(parts), shapes, closest, adjacency, {});
              score_sum = 0;
              for (const float v : r) score_sum += v;
            },
            5);
        char score_note[160];
        std::snprintf(score_note, sizeof score_note,
                      "decode + latent neighbours + rigid fits + p80 on backend %s; mean r_deform "
                      "%.3g m",
                      bench.backend_name().c_str(), score_sum / scored);
        bench.add("mesh_ae_score", size, score, double(scored), "latents/s", 0.0, score_note);
      }
    }
  }
  torch::set_num_threads(restore_threads);
  omp_set_num_threads(restore_threads);
}

}  // namespace

ARAPD_REGISTER_BENCH("mesh_ae", bench_mesh_ae);

}  // namespace arapd::bench
