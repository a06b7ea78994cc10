// The cuda backend's marching_cubes (gpu/cuda/cuda_backend.h) over the classify, scan and
// generate launchers of gpu/cuda/marching_cubes.cu.
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "geometry/core/error.h"
#include "gpu/argument_checks.h"
#include "gpu/cuda/cuda_backend.h"
#include "gpu/cuda/cuda_context.h"
#include "gpu/cuda/kernels.h"

namespace arapd::gpu {
namespace {

using cuda::check;

// The message of geometry/kernels/marching_cubes.cpp for the first non-finite sample (linear index
// s).
[[noreturn]] void throw_mc_value(const geometry::ScalarGridView& g, std::int64_t s) {
  const std::int64_t k = s % g.nz, r = s / g.nz;
  std::ostringstream m;
  m << "marching_cubes: grid value [" << r / g.ny << ", " << r % g.ny << ", " << k << "] of the "
    << g.nx << "x" << g.ny << "x" << g.nz << " grid is " << g.values[s]
    << "; expected a finite float";
  throw geometry::InputError(m.str());
}

// One validated grid: upload, classify (also finding the first non-finite sample), scan, read
// back the totals (the one read-back before the end), generate, download V and F.
geometry::TriMesh marching_cubes_one(CudaContext& context, const geometry::ScalarGridView& g,
                                     float iso) {
  geometry::TriMesh mesh;
  mesh.V.resize(0, 3);
  mesh.F.resize(0, 3);
  const std::int64_t N = g.num_values();
  if (g.nx < 2 || g.ny < 2 || g.nz < 2) {
    // No cubes; the values still have to be finite, as on the CPU.
    for (std::int64_t s = 0; s < N; ++s) {
      if (!std::isfinite(g.values[s])) throw_mc_value(g, s);
    }
    return mesh;
  }
  // Triangle counts per cube are <= 5, so 5 N bounds the scanned totals held in uint32.
  if (5 * N > std::int64_t{0xffffffff}) {
    throw geometry::InputError("marching_cubes: the " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                               " grid is too large for the cuda backend (5 nx ny nz must stay "
                               "below 2^32)");
  }
  cuda::MarchingCubesArgs a;
  a.values =
      static_cast<const float*>(context.upload(CudaContext::kIn, g.values, N * sizeof(float)));
  a.table = static_cast<const std::uint8_t*>(context.slots[CudaContext::kTable].ptr);
  a.nx = g.nx;
  a.ny = g.ny;
  a.nz = g.nz;
  a.iso = iso;
  a.counts = context.buffer_as<std::uint32_t>(CudaContext::kScratch, 8 * N);
  for (int c = 0; c < 3; ++c) {
    a.origin[c] = g.box.origin[c];
    a.spacing[c] = g.box.spacing[c];
  }
  const std::size_t temp_bytes = cuda::marching_cubes_scan_temp_bytes(N);
  void* temp = context.buffer(CudaContext::kScratch2, temp_bytes);
  auto* totals = context.buffer_as<std::uint64_t>(CudaContext::kTotals, 3);
  // totals[2]: first non-finite sample, UINT64_MAX when none.
  check(cudaMemsetAsync(totals, 0xff, 3 * sizeof(std::uint64_t), context.stream),
        "cudaMemsetAsync");
  cuda::launch_marching_cubes_classify(a, totals + 2, context.stream);
  cuda::launch_marching_cubes_scan(a.counts, N, temp, temp_bytes, totals, context.stream);
  std::uint64_t host_totals[3];
  context.download(host_totals, totals, sizeof host_totals);
  context.sync("marching_cubes classify and scan");
  if (host_totals[2] != std::numeric_limits<std::uint64_t>::max()) {
    throw_mc_value(g, static_cast<std::int64_t>(host_totals[2]));
  }
  const std::uint64_t nv = host_totals[0], nt = host_totals[1];
  constexpr std::uint64_t kMaxIndex = std::numeric_limits<geometry::Index>::max();
  if (nv > kMaxIndex || nt > kMaxIndex) {
    throw geometry::InputError("marching_cubes: the surface of this " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) + " grid has " +
                               std::to_string(nv) + " vertices and " + std::to_string(nt) +
                               " triangles, more than the 2^31 - 1 an Index holds");
  }
  mesh.V.resize(static_cast<Eigen::Index>(nv), 3);
  mesh.F.resize(static_cast<Eigen::Index>(nt), 3);
  if (nv == 0 && nt == 0) return mesh;
  a.V = context.buffer_as<double>(CudaContext::kOut, 3 * nv);
  a.F = context.buffer_as<std::int32_t>(CudaContext::kOut2, 3 * nt);
  cuda::launch_marching_cubes_generate(a, context.stream);
  context.download(mesh.V.data(), a.V, 3 * nv * sizeof(double));
  context.download(mesh.F.data(), a.F, 3 * nt * sizeof(std::int32_t));
  context.sync("marching_cubes generate");
  return mesh;
}

}  // namespace

std::vector<geometry::TriMesh> CudaBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  // The box, size and iso checks on the host for every grid first; the values are checked on
  // the device by classify. Where grid s fails a host check, an earlier grid with a non-finite
  // value is reported instead (checked on the host then), which is the cpu backend's order.
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_mc_grid(grids[s], iso);
    } catch (const geometry::InputError& e) {
      for (std::size_t t = 0; t < s; ++t) {
        const geometry::ScalarGridView& g = grids[t];
        for (std::int64_t x = 0; x < g.num_values(); ++x) {
          if (std::isfinite(g.values[x])) continue;
          try {
            throw_mc_value(g, x);
          } catch (const geometry::InputError& v) {
            throw geometry::InputError("grid " + std::to_string(t) + ": " + v.what());
          }
        }
      }
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  DeviceGuard guard(context_->device);
  std::vector<geometry::TriMesh> meshes(grids.size());
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      meshes[s] = marching_cubes_one(*context_, grids[s], iso);
    } catch (const geometry::InputError& e) {
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  return meshes;
}

}  // namespace arapd::gpu
