// Per-row nearest-rank percentile on CUDA: the port of shaders/percentile.comp (same algorithm,
// same keys), so results are bit-identical to the cpu and vulkan backends. The CPU reference and
// the exact definition are in geometry/kernels/percentile.h; the host computes the 0-based rank
// exactly as geometry/kernels/percentile.cpp does.
//
// One block of 256 threads per row. Radix select on order-preserving uint32 keys (-inf < finite
// < +inf < NaN, -0 before +0): the key range [lo, hi] of the row (block min/max), which answers
// p = 0 and p = 100 at once; then passes over the 8 leading bits of (key - lo) within the range
// still open, each a shared-memory histogram + a 256-bucket scan that keeps the bucket holding
// the rank, until the range is a single key (at most 4 passes). Once the surviving candidates fit
// in shared memory (kCap) they are gathered there, so later passes do not re-read the row.

#include <cstdint>
#include <stdexcept>

#include "gpu/cuda/kernels.h"

namespace arapd::gpu::cuda {
namespace {

constexpr std::uint32_t kGroup = kPercentileBlock;
constexpr std::uint32_t kCap = 2048;            // candidates gathered in shared memory (8 KiB)
constexpr std::uint32_t kNanKey = 0xffffffffu;  // every NaN, after +inf (0xff800000)

__device__ __forceinline__ std::uint32_t key_of(std::uint32_t u) {
  if ((u & 0x7fffffffu) > 0x7f800000u) return kNanKey;
  return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

__device__ __forceinline__ std::uint32_t value_of(std::uint32_t key) {
  if (key > 0xff800000u) return 0x7fc00000u;  // std::numeric_limits<float>::quiet_NaN()
  return (key & 0x80000000u) != 0u ? (key ^ 0x80000000u) : ~key;
}

__global__ void __launch_bounds__(kPercentileBlock)
    percentile_kernel(const std::uint32_t* __restrict__ values, std::int64_t first_row,
                      std::uint32_t cols, std::uint32_t rank0, std::uint32_t* __restrict__ out) {
  __shared__ std::uint32_t hist[256];
  __shared__ std::uint32_t cand[kCap];
  __shared__ std::uint32_t s_lo, s_hi, s_digit, s_rank, s_count, s_fill;

  const std::int64_t row = first_row + blockIdx.x;
  const std::uint32_t tid = threadIdx.x;
  const std::uint32_t* v = values + row * static_cast<std::int64_t>(cols);

  // Key range of the row.
  std::uint32_t lo = 0xffffffffu, hi = 0u;
  for (std::uint32_t i = tid; i < cols; i += kGroup) {
    const std::uint32_t key = key_of(__ldg(v + i));
    lo = min(lo, key);
    hi = max(hi, key);
  }
  if (tid == 0) {
    s_lo = 0xffffffffu;
    s_hi = 0u;
  }
  __syncthreads();
  atomicMin(&s_lo, lo);
  atomicMax(&s_hi, hi);
  __syncthreads();
  lo = s_lo;
  hi = s_hi;

  std::uint32_t rank = rank0;
  if (rank == 0u) hi = lo;
  if (rank == cols - 1u) lo = hi;
  // Open range: the answer is a key in [lo, lo + range], rank counted from lo. Every value below
  // is the same in all threads, so the loop and its barriers are uniform over the block.
  std::uint32_t range = hi - lo;
  bool cached = false;  // candidates are cand[0, n) instead of the row
  std::uint32_t n = 0u;
  while (range != 0u) {
    const int msb = 31 - __clz(range);
    const std::uint32_t shift = static_cast<std::uint32_t>(msb > 7 ? msb - 7 : 0);  // < 256
    hist[tid] = 0u;
    __syncthreads();
    if (cached) {
      for (std::uint32_t i = tid; i < n; i += kGroup) {
        const std::uint32_t d = cand[i] - lo;
        if (d <= range) atomicAdd(&hist[d >> shift], 1u);
      }
    } else {
      for (std::uint32_t i = tid; i < cols; i += kGroup) {
        const std::uint32_t d = key_of(__ldg(v + i)) - lo;  // keys below lo wrap above range
        if (d <= range) atomicAdd(&hist[d >> shift], 1u);
      }
    }
    __syncthreads();
    // Inclusive Hillis-Steele scan of the 256 bucket counts.
    for (std::uint32_t offset = 1u; offset < kGroup; offset <<= 1u) {
      const std::uint32_t add = tid >= offset ? hist[tid - offset] : 0u;
      __syncthreads();
      hist[tid] += add;
      __syncthreads();
    }
    const std::uint32_t inclusive = hist[tid];
    const std::uint32_t exclusive = tid == 0u ? 0u : hist[tid - 1u];
    if (exclusive <= rank && rank < inclusive) {  // exactly one bucket holds the rank
      s_digit = tid;
      s_rank = rank - exclusive;
      s_count = inclusive - exclusive;
    }
    __syncthreads();
    const std::uint32_t first = s_digit << shift;  // <= range
    const std::uint32_t count = s_count;
    rank = s_rank;
    lo += first;
    range = shift == 0u ? 0u : min(range - first, (1u << shift) - 1u);
    if (!cached && range != 0u && count <= kCap) {
      if (tid == 0u) s_fill = 0u;
      __syncthreads();
      for (std::uint32_t i = tid; i < cols; i += kGroup) {
        const std::uint32_t key = key_of(__ldg(v + i));
        if (key - lo <= range) {
          const std::uint32_t slot = atomicAdd(&s_fill, 1u);  // < count <= kCap; guarded anyway
          if (slot < kCap) cand[slot] = key;
        }
      }
      cached = true;
      n = count;
    }
    __syncthreads();  // hist, cand and s_* are complete / read before the next pass rewrites them
  }
  if (tid == 0u) out[row] = value_of(lo);
}

}  // namespace

void probe_kernels() {
  cudaFuncAttributes attributes;
  check(cudaFuncGetAttributes(&attributes, percentile_kernel), "kernel image for this device");
}

void launch_percentile(const float* values, std::int64_t rows, std::int64_t cols,
                       std::uint32_t rank, float* out, cudaStream_t stream) {
  if (rows <= 0) return;
  if (cols < 1 || cols > 0xffffffffLL || rank >= cols) {
    throw std::invalid_argument("cuda percentile: cols must be in [1, 2^32) and rank < cols");
  }
  // Floats as raw bits: reading them as uint keeps NaN payloads and -0 exactly.
  const auto* bits = reinterpret_cast<const std::uint32_t*>(values);
  auto* result = reinterpret_cast<std::uint32_t*>(out);
  constexpr std::int64_t kMaxGrid = 0x7fffffff;
  for (std::int64_t first = 0; first < rows; first += kMaxGrid) {
    const std::int64_t n = rows - first < kMaxGrid ? rows - first : kMaxGrid;
    percentile_kernel<<<static_cast<unsigned>(n), kGroup, 0, stream>>>(
        bits, first, static_cast<std::uint32_t>(cols), rank, result);
    check(cudaGetLastError(), "percentile kernel launch");
  }
}

}  // namespace arapd::gpu::cuda
