// Marching cubes on CUDA (Lorensen & Cline 1987; the CPU reference and the exact output
// definition are in geometry/kernels/marching_cubes.h), the three steps that header names for a GPU
// port, all on the device:
//   classify  one thread per sample s = (i ny + j) nz + k: for each axis a, counts[slot] = 1 when
//             the grid edge {p, p + e_a} exists and its ends differ in sign (inside = value <
//             iso), slot = ((i ny + j) 3 + a) nz + k (the documented vertex key); and
//             counts[3N + s] = the case table's triangle count of cube s (0 on the high faces);
//   scan      exclusive prefix sums of both parts with cub::DeviceScan, and the two totals;
//   generate  one thread per sample: each crossed edge writes its vertex at its scanned index,
//             each cube its triangles at its scanned offset, in table order, each cube edge
//             mapped to its global slot's vertex index.
// Vertex order (by slot) and triangle order (by cube, then table order) are the CPU's, so F is
// identical; positions are computed in double without fused multiply-adds, as the CPU does, so V
// is identical too. The case table is geometry/kernels/marching_cubes_table.h's, uploaded as bytes.

#include <cstdint>
#include <stdexcept>

#include <cub/device/device_scan.cuh>

#include "gpu/cuda/kernels.h"

namespace arapd::gpu::cuda {
namespace {

constexpr int kMcBlock = 128;
constexpr int kEdgeBase = 256;               // triangles[256][15] start here in the table bytes
constexpr int kCornerBase = 256 + 256 * 15;  // kCubeEdgeCorner[e][0] for the 12 edges

struct Sample {
  std::int64_t i, j, k, r;  // r = i ny + j, the sample's grid row
};

__device__ __forceinline__ Sample sample_of(std::int64_t s, std::int64_t ny, std::int64_t nz) {
  Sample p;
  p.k = s % nz;
  p.r = s / nz;
  p.j = p.r % ny;
  p.i = p.r / ny;
  return p;
}

__device__ __forceinline__ int cube_case(const float* __restrict__ values, float iso,
                                         const Sample& p, std::int64_t ny, std::int64_t nz) {
  int code = 0;
#pragma unroll
  for (int c = 0; c < 8; ++c) {
    const std::int64_t s =
        ((p.i + (c & 1)) * ny + p.j + ((c >> 1) & 1)) * nz + p.k + ((c >> 2) & 1);
    if (__ldg(values + s) < iso) code |= 1 << c;
  }
  return code;
}

__global__ void __launch_bounds__(kMcBlock)
    classify_kernel(MarchingCubesArgs g, unsigned long long* __restrict__ first_bad) {
  const std::int64_t s = static_cast<std::int64_t>(blockIdx.x) * kMcBlock + threadIdx.x;
  const std::int64_t N = g.nx * g.ny * g.nz;
  if (s >= N) return;
  if (!isfinite(__ldg(g.values + s))) atomicMin(first_bad, static_cast<unsigned long long>(s));
  const Sample p = sample_of(s, g.ny, g.nz);
  const std::int64_t next[3] = {g.ny * g.nz, g.nz, 1};
  const bool has[3] = {p.i + 1 < g.nx, p.j + 1 < g.ny, p.k + 1 < g.nz};
  const bool in0 = __ldg(g.values + s) < g.iso;
#pragma unroll
  for (int a = 0; a < 3; ++a) {
    const std::int64_t slot = (p.r * 3 + a) * g.nz + p.k;
    g.counts[slot] = (has[a] && in0 != (__ldg(g.values + s + next[a]) < g.iso)) ? 1u : 0u;
  }
  const bool cube = has[0] && has[1] && has[2];
  g.counts[3 * N + s] = cube ? __ldg(g.table + cube_case(g.values, g.iso, p, g.ny, g.nz)) : 0u;
}

// totals = (#V, #F) from the last entries of the exclusive scans and of the counts.
__global__ void totals_kernel(const std::uint32_t* __restrict__ counts,
                              const std::uint32_t* __restrict__ scanned, std::int64_t N,
                              std::uint64_t* __restrict__ totals) {
  if (threadIdx.x != 0 || blockIdx.x != 0) return;
  totals[0] = std::uint64_t{scanned[3 * N - 1]} + counts[3 * N - 1];
  totals[1] = std::uint64_t{scanned[4 * N - 1]} + counts[4 * N - 1];
}

__global__ void __launch_bounds__(kMcBlock) generate_kernel(MarchingCubesArgs g) {
  const std::int64_t s = static_cast<std::int64_t>(blockIdx.x) * kMcBlock + threadIdx.x;
  const std::int64_t N = g.nx * g.ny * g.nz;
  if (s >= N) return;
  // The exclusive prefix sums of the counts: first vertex / triangle index of each slot / cube.
  const std::uint32_t* __restrict__ first = g.counts + 4 * N;
  const Sample p = sample_of(s, g.ny, g.nz);
  const std::int64_t next[3] = {g.ny * g.nz, g.nz, 1};
  const bool has[3] = {p.i + 1 < g.nx, p.j + 1 < g.ny, p.k + 1 < g.nz};
  const float f0 = __ldg(g.values + s);
  const bool in0 = f0 < g.iso;
  const double iso = g.iso;
#pragma unroll
  for (int a = 0; a < 3; ++a) {
    if (!has[a]) continue;
    const float f1 = __ldg(g.values + s + next[a]);
    if (in0 == (f1 < g.iso)) continue;
    const std::int64_t slot = (p.r * 3 + a) * g.nz + p.k;
    const std::int64_t v = first[slot];
    // As geometry/kernels/marching_cubes.cpp: t in double, p[a] += t, V = o + h p, each operation
    // rounded on its own (the _rn intrinsics keep nvcc from fusing them).
    const double v0 = f0, v1 = f1;
    const double t = __ddiv_rn(__dsub_rn(iso, v0), __dsub_rn(v1, v0));
    double q[3] = {static_cast<double>(p.i), static_cast<double>(p.j), static_cast<double>(p.k)};
    q[a] = __dadd_rn(q[a], t);
#pragma unroll
    for (int c = 0; c < 3; ++c)
      g.V[3 * v + c] = __dadd_rn(g.origin[c], __dmul_rn(g.spacing[c], q[c]));
  }
  if (!(has[0] && has[1] && has[2])) return;
  const int code = cube_case(g.values, g.iso, p, g.ny, g.nz);
  const int nt = __ldg(g.table + code);
  const std::int64_t out_t = first[3 * N + s];
  for (int t = 0; t < nt; ++t) {
#pragma unroll
    for (int c = 0; c < 3; ++c) {
      const int e = static_cast<std::int8_t>(__ldg(g.table + kEdgeBase + code * 15 + 3 * t + c));
      const int c0 = __ldg(g.table + kCornerBase + e);
      const int a = e / 4;
      const std::int64_t slot = (((p.i + (c0 & 1)) * g.ny + p.j + ((c0 >> 1) & 1)) * 3 + a) * g.nz +
                                p.k + ((c0 >> 2) & 1);
      g.F[3 * (out_t + t) + c] = static_cast<std::int32_t>(first[slot]);
    }
  }
}

unsigned blocks_for(std::int64_t N) {
  const std::int64_t blocks = (N + kMcBlock - 1) / kMcBlock;
  if (blocks > 0x7fffffff) throw std::invalid_argument("cuda marching_cubes: grid too large");
  return static_cast<unsigned>(blocks);
}

}  // namespace

void launch_marching_cubes_classify(const MarchingCubesArgs& args, std::uint64_t* first_bad,
                                    cudaStream_t stream) {
  static_assert(sizeof(std::uint64_t) == sizeof(unsigned long long), "atomicMin on uint64");
  const std::int64_t N = args.nx * args.ny * args.nz;
  if (N <= 0) return;
  classify_kernel<<<blocks_for(N), kMcBlock, 0, stream>>>(
      args, reinterpret_cast<unsigned long long*>(first_bad));
  check(cudaGetLastError(), "marching_cubes classify kernel launch");
}

std::size_t marching_cubes_scan_temp_bytes(std::int64_t N) {
  std::size_t edges = 0, cubes = 0;
  const std::uint32_t* in = nullptr;
  std::uint32_t* out = nullptr;
  check(cub::DeviceScan::ExclusiveSum(nullptr, edges, in, out, 3 * N),
        "marching_cubes scan (temporary storage size)");
  check(cub::DeviceScan::ExclusiveSum(nullptr, cubes, in, out, N),
        "marching_cubes scan (temporary storage size)");
  return edges > cubes ? edges : cubes;
}

void launch_marching_cubes_scan(std::uint32_t* counts, std::int64_t N, void* temp,
                                std::size_t temp_bytes, std::uint64_t* totals,
                                cudaStream_t stream) {
  if (N <= 0) return;
  // The scans write to the second half of `counts` (8 N words in all: counts, then scanned), so
  // the totals kernel can still read the last counts; see CudaBackend::marching_cubes.
  std::uint32_t* scanned = counts + 4 * N;
  std::size_t bytes = temp_bytes;
  check(cub::DeviceScan::ExclusiveSum(temp, bytes, counts, scanned, 3 * N, stream),
        "marching_cubes vertex scan");
  bytes = temp_bytes;
  check(cub::DeviceScan::ExclusiveSum(temp, bytes, counts + 3 * N, scanned + 3 * N, N, stream),
        "marching_cubes triangle scan");
  totals_kernel<<<1, 1, 0, stream>>>(counts, scanned, N, totals);
  check(cudaGetLastError(), "marching_cubes totals kernel launch");
}

void launch_marching_cubes_generate(const MarchingCubesArgs& args, cudaStream_t stream) {
  const std::int64_t N = args.nx * args.ny * args.nz;
  if (N <= 0) return;
  generate_kernel<<<blocks_for(N), kMcBlock, 0, stream>>>(args);
  check(cudaGetLastError(), "marching_cubes generate kernel launch");
}

}  // namespace arapd::gpu::cuda
