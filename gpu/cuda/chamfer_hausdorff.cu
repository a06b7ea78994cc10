// Brute-force nearest-neighbour distances for Chamfer/Hausdorff on CUDA (the CPU reference and
// the exact definitions are in geometry/kernels/chamfer_hausdorff.h; the structure follows
// shaders/chamfer_hausdorff.comp, with the reduction on the device).
//
// A directed job is "every point of a query set against every point of a target set"; job g of
// a call is direction g % 2 of pair g / 2 (kernels.h). Blocks are flattened over (job, block of
// kChamferBlock * kChamferQueriesPerThread query points). The target set streams through shared
// memory in tiles of kChamferBlock points (float4, one broadcast load per target); each thread
// keeps the float32 minimum squared distance of its queries (differences in float, then the sum
// of squares). The block then reduces sqrt, square and max of its queries in double into one
// partial; a second kernel adds each job's partials in block order (deterministic, no atomics),
// so only 3 doubles per job leave the device, or just the measure per pair.

#include <cstdint>
#include <stdexcept>

#include "gpu/cuda/kernels.h"

namespace arapd::gpu::cuda {
namespace {

constexpr int kBlock = kChamferBlock;
constexpr int kQpt = kChamferQueriesPerThread;
constexpr int kQueriesPerBlock = kBlock * kQpt;
// Blocks per launch are capped so the partials (3 doubles per block) stay within 384 MiB.
constexpr std::int64_t kMaxBlocksPerLaunch = std::int64_t{1} << 24;

struct Job {
  const float* query;
  std::int64_t query_count;
  const float* target;
  std::int64_t target_count;
};

__device__ __forceinline__ Job job_of(const ChamferArgs& c, std::int64_t g) {
  const std::int64_t k = g / 2;
  std::int64_t a, b;
  if (c.pairs != nullptr) {
    a = __ldg(c.pairs + 2 * k);
    b = __ldg(c.pairs + 2 * k + 1);
  } else {
    a = k / c.num_b;
    b = k % c.num_b;
  }
  const float* A = c.A + 3 * a * c.na;
  const float* B = c.B + 3 * b * c.nb;
  if (g % 2 == 0) return {A, c.na, B, c.nb};
  return {B, c.nb, A, c.na};
}

std::int64_t blocks_per_job(const ChamferArgs& c) {
  const std::int64_t n = c.na > c.nb ? c.na : c.nb;
  return n < 1 ? 1 : (n + kQueriesPerBlock - 1) / kQueriesPerBlock;
}

__global__ void __launch_bounds__(kBlock)
    partial_kernel(ChamferArgs c, std::int64_t first_job, std::int64_t bpj,
                   double* __restrict__ partials) {
  __shared__ float4 tile[kBlock];
  __shared__ double red[3][kBlock];
  const std::int64_t local_job = blockIdx.x / bpj;
  const std::int64_t blk = blockIdx.x % bpj;
  const Job job = job_of(c, first_job + local_job);
  const std::int64_t q0 = blk * kQueriesPerBlock;
  if (q0 >= job.query_count) return;  // uniform over the block: this set is the smaller one
  const int tid = threadIdx.x;

  float qx[kQpt], qy[kQpt], qz[kQpt], best[kQpt];
  bool valid[kQpt];
#pragma unroll
  for (int l = 0; l < kQpt; ++l) {
    const std::int64_t q = q0 + tid + l * kBlock;
    valid[l] = q < job.query_count;
    const std::int64_t src = valid[l] ? q : 0;
    qx[l] = __ldg(job.query + 3 * src);
    qy[l] = __ldg(job.query + 3 * src + 1);
    qz[l] = __ldg(job.query + 3 * src + 2);
    best[l] = __int_as_float(0x7f800000);  // +inf
  }
  for (std::int64_t t0 = 0; t0 < job.target_count; t0 += kBlock) {
    const std::int64_t t = t0 + tid;
    if (t < job.target_count) {
      tile[tid] = make_float4(__ldg(job.target + 3 * t), __ldg(job.target + 3 * t + 1),
                              __ldg(job.target + 3 * t + 2), 0.0f);
    }
    __syncthreads();
    const int m = job.target_count - t0 < kBlock ? static_cast<int>(job.target_count - t0) : kBlock;
    for (int k = 0; k < m; ++k) {
      const float4 p = tile[k];
#pragma unroll
      for (int l = 0; l < kQpt; ++l) {
        const float dx = qx[l] - p.x, dy = qy[l] - p.y, dz = qz[l] - p.z;
        best[l] = fminf(best[l], dx * dx + dy * dy + dz * dz);
      }
    }
    __syncthreads();  // the tile is read by all before the next one overwrites it
  }

  double sum = 0.0, sum_sq = 0.0, mx = 0.0;
#pragma unroll
  for (int l = 0; l < kQpt; ++l) {
    if (!valid[l]) continue;
    const double d2 = best[l];
    const double d = sqrt(d2);
    sum += d;
    sum_sq += d2;
    mx = fmax(mx, d);
  }
  red[0][tid] = sum;
  red[1][tid] = sum_sq;
  red[2][tid] = mx;
  __syncthreads();
  for (int stride = kBlock / 2; stride > 0; stride /= 2) {
    if (tid < stride) {
      red[0][tid] += red[0][tid + stride];
      red[1][tid] += red[1][tid + stride];
      red[2][tid] = fmax(red[2][tid], red[2][tid + stride]);
    }
    __syncthreads();
  }
  if (tid == 0) {
    double* out = partials + 3 * (local_job * bpj + blk);
    out[0] = red[0][0];
    out[1] = red[1][0];
    out[2] = red[2][0];
  }
}

// One thread per job: its partials in block order (only the blocks that had queries).
__global__ void finish_kernel(ChamferArgs c, std::int64_t first_job, std::int64_t num_jobs,
                              std::int64_t bpj, const double* __restrict__ partials,
                              double* __restrict__ sums) {
  const std::int64_t local_job = static_cast<std::int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (local_job >= num_jobs) return;
  const std::int64_t g = first_job + local_job;
  const Job job = job_of(c, g);
  const std::int64_t blocks = (job.query_count + kQueriesPerBlock - 1) / kQueriesPerBlock;
  double sum = 0.0, sum_sq = 0.0, mx = 0.0;
  for (std::int64_t b = 0; b < blocks; ++b) {
    const double* p = partials + 3 * (local_job * bpj + b);
    sum += p[0];
    sum_sq += p[1];
    mx = fmax(mx, p[2]);
  }
  sums[3 * g] = sum;
  sums[3 * g + 1] = sum_sq;
  sums[3 * g + 2] = mx;
}

// As geometry::chamfer_hausdorff_from_sums, then geometry::chamfer_measure.
__global__ void measure_kernel(ChamferArgs c, const double* __restrict__ sums, int measure,
                               double* __restrict__ out) {
  const std::int64_t k = static_cast<std::int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (k >= c.num_pairs) return;
  const double* ab = sums + 6 * k;
  const double* ba = ab + 3;
  double r;
  if (measure == 2) {
    r = fmax(ab[2], ba[2]);
  } else {
    const int s = measure == 1 ? 1 : 0;  // sum of distances or of squared distances
    r = ab[s] / static_cast<double>(c.na) + ba[s] / static_cast<double>(c.nb);
  }
  out[k] = r;
}

}  // namespace

std::int64_t chamfer_jobs_per_launch(const ChamferArgs& args) {
  const std::int64_t total = 2 * args.num_pairs;
  const std::int64_t bpj = blocks_per_job(args);
  std::int64_t jobs = kMaxBlocksPerLaunch / bpj;
  if (jobs < 1) jobs = 1;
  return jobs < total ? jobs : total;
}

std::int64_t chamfer_scratch_doubles(const ChamferArgs& args) {
  return 3 * chamfer_jobs_per_launch(args) * blocks_per_job(args);
}

void launch_chamfer_sums(const ChamferArgs& args, double* scratch, double* sums,
                         cudaStream_t stream) {
  if (args.num_pairs <= 0) return;
  if (args.na < 1 || args.nb < 1) {
    throw std::invalid_argument("cuda chamfer_hausdorff: empty point set");
  }
  const std::int64_t total = 2 * args.num_pairs;
  const std::int64_t bpj = blocks_per_job(args);
  const std::int64_t chunk = chamfer_jobs_per_launch(args);
  if (chunk * bpj > 0x7fffffff) {
    throw std::invalid_argument("cuda chamfer_hausdorff: point sets too large for one launch");
  }
  for (std::int64_t first = 0; first < total; first += chunk) {
    const std::int64_t n = total - first < chunk ? total - first : chunk;
    partial_kernel<<<static_cast<unsigned>(n * bpj), kBlock, 0, stream>>>(args, first, bpj,
                                                                          scratch);
    check(cudaGetLastError(), "chamfer_hausdorff partial kernel launch");
    constexpr int kFinish = 256;
    finish_kernel<<<static_cast<unsigned>((n + kFinish - 1) / kFinish), kFinish, 0, stream>>>(
        args, first, n, bpj, scratch, sums);
    check(cudaGetLastError(), "chamfer_hausdorff finish kernel launch");
  }
}

void launch_chamfer_measure(const ChamferArgs& args, const double* sums, int measure, double* out,
                            cudaStream_t stream) {
  if (args.num_pairs <= 0) return;
  constexpr int kThreads = 256;
  const std::int64_t blocks = (args.num_pairs + kThreads - 1) / kThreads;
  if (blocks > 0x7fffffff) throw std::invalid_argument("cuda chamfer_hausdorff: too many pairs");
  measure_kernel<<<static_cast<unsigned>(blocks), kThreads, 0, stream>>>(args, sums, measure, out);
  check(cudaGetLastError(), "chamfer_hausdorff measure kernel launch");
}

}  // namespace arapd::gpu::cuda
