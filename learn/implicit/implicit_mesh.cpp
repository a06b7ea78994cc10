#include "learn/implicit/implicit_mesh.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "geometry/mesh/drop_small_components.h"
#include "geometry/mesh/surface_topology.h"

namespace arapd::learn {

ImplicitMesh mesh_implicit(ImplicitDecoder& decoder, const torch::Tensor& z, gpu::Backend& backend,
                           const ImplicitMeshOptions& options) {
  TORCH_CHECK(z.dim() == 1, "mesh_implicit: z must be (d), got ", z.sizes());
  using Clock = std::chrono::steady_clock;
  const auto device = decoder->parameters().front().device();
  const torch::Tensor code = z.to(device, torch::kFloat).unsqueeze(0);
  // Eval mode while sampling, the caller's mode back afterwards (also when f throws).
  struct EvalMode {
    ImplicitDecoder& d;
    bool was_training;
    ~EvalMode() { d->train(was_training); }
  } mode{decoder, decoder->is_training()};
  decoder->eval();
  // On the CPU, the fused forward with the code folded in (learn/implicit/
  // implicit_decoder_kernels.h); elsewhere LibTorch's.
  const bool fused = device.is_cpu() && options.fused;
  const PackedDecoder packed = fused ? decoder->pack(z) : PackedDecoder{};
  const int threads = options.threads > 0
                          ? options.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const geometry::GridFunction f = [&](const Eigen::Ref<const geometry::MatrixX3d>& p,
                                       Eigen::Ref<Eigen::VectorXf> values) {
    if (fused) {
      implicit_decoder_forward(packed, p.data(), p.rows(), p.outerStride(), values.data(),
                               geometry::best_simd_level(), threads);
      return;
    }
    torch::NoGradGuard no_grad;
    // MatrixX3d is row-major: (P, 3) with the Ref's outer stride.
    const torch::Tensor x = torch::from_blob(const_cast<double*>(p.data()), {p.rows(), 3},
                                             {p.outerStride(), 1}, torch::kDouble)
                                .to(device, torch::kFloat)
                                .unsqueeze(0);
    const torch::Tensor g = decoder->forward(x, code).squeeze(0).to(torch::kCPU).contiguous();
    values = Eigen::Map<const Eigen::VectorXf>(g.data_ptr<float>(), g.size(0));
  };
  ImplicitMesh out;
  auto start = Clock::now();
  const geometry::CoarseToFineGrid grid =
      geometry::coarse_to_fine_grid(f, options.lo, options.hi, options.grid);
  out.grid_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  out.evaluations = grid.evaluations;
  out.dense_samples = grid.dense_samples;
  start = Clock::now();
  out.mesh = std::move(backend.marching_cubes({grid.grid.view()}, options.grid.iso).front());
  if (options.min_component_fraction > 0) {
    geometry::DroppedComponents kept =
        geometry::drop_small_components(out.mesh, options.min_component_fraction);
    out.mesh = std::move(kept.mesh);
    out.dropped_components = kept.dropped;
    out.dropped_area = kept.dropped_area;
  }
  out.marching_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  out.empty = out.mesh.F.rows() == 0;
  if (out.empty) return out;
  const geometry::SurfaceTopology topology = geometry::surface_topology(out.mesh.F);
  out.components = int(topology.per_component.size());
  out.closed = true;
  for (const auto& c : topology.per_component) {
    out.closed = out.closed && c.is_closed_oriented_manifold();
    out.genus.push_back(int(c.genus()));
  }
  return out;
}

}  // namespace arapd::learn
