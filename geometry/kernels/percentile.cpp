#include "geometry/kernels/percentile.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/kernels/percentile_rank.h"

namespace arapd::geometry {
namespace {

constexpr std::uint32_t kNanKey = 0xffffffffu;  // every NaN, after +inf (0xff800000)
constexpr int kDigitBits = 11;                  // 2048 buckets: 8 KiB histogram, stays in L1
constexpr std::int64_t kSmall = 64;             // below this many candidates, nth_element

// Order-preserving map float -> uint32: flip all bits of negatives, set the sign bit of
// positives; NaNs map to the largest key.
inline std::uint32_t key_of(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  const std::uint32_t key = (u & 0x80000000u) ? ~u : (u | 0x80000000u);
  return (u & 0x7fffffffu) > 0x7f800000u ? kNanKey : key;
}

inline float value_of(std::uint32_t key) {
  if (key > 0xff800000u) return std::numeric_limits<float>::quiet_NaN();
  const std::uint32_t u = (key & 0x80000000u) ? (key ^ 0x80000000u) : ~key;
  float x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

// Keys of one row and their range; a plain loop the compiler vectorizes per target.
__attribute__((target_clones("avx2", "default"))) void row_keys(const float* row, std::int64_t n,
                                                                std::uint32_t* keys,
                                                                std::uint32_t* kmin,
                                                                std::uint32_t* kmax) {
  std::uint32_t lo = 0xffffffffu, hi = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    const std::uint32_t k = key_of(row[i]);
    keys[i] = k;
    lo = std::min(lo, k);
    hi = std::max(hi, k);
  }
  *kmin = lo;
  *kmax = hi;
}

// The (rank + 1)-th smallest key of keys[0, n) (keys is overwritten).
std::uint32_t select_key(std::uint32_t* keys, std::int64_t n, std::int64_t rank, std::uint32_t lo,
                         std::uint32_t hi, std::vector<std::uint32_t>& hist) {
  std::uint32_t range = hi - lo;
  while (true) {
    if (range == 0) return lo;
    if (n <= kSmall) {
      std::nth_element(keys, keys + rank, keys + n);
      return keys[rank];
    }
    // Bucket by the top kDigitBits bits of (key - lo) within the present range.
    const int bits = 32 - __builtin_clz(range);
    const int shift = std::max(0, bits - kDigitBits);
    const std::uint32_t buckets = (range >> shift) + 1;
    std::fill(hist.begin(), hist.begin() + buckets, 0u);
    for (std::int64_t i = 0; i < n; ++i) ++hist[(keys[i] - lo) >> shift];
    std::uint32_t b = 0;
    std::int64_t below = 0;
    while (below + hist[b] <= rank) below += hist[b++];
    // Keep the bucket holding the rank (in-place compaction: write index <= read index).
    std::int64_t m = 0;
    for (std::int64_t i = 0; i < n; ++i) {
      const std::uint32_t k = keys[i];
      keys[m] = k;
      m += ((k - lo) >> shift) == b;
    }
    rank -= below;
    n = m;
    const std::uint32_t base = b << shift;
    range = std::min<std::uint32_t>(range - base, shift == 0 ? 0u : (1u << shift) - 1u);
    lo += base;
  }
}

}  // namespace

void percentile(const float* values, std::int64_t rows, std::int64_t cols, double p, float* out) {
  if (!(p >= 0.0 && p <= 100.0)) {
    throw InputError("percentile: p = " + std::to_string(p) + ", expected [0, 100]");
  }
  if (rows <= 0) return;
  if (cols < 1) {
    throw InputError("percentile: rows have " + std::to_string(cols) +
                     " values, expected at least 1");
  }
  const std::int64_t rank = percentile_rank(p, cols) - 1;
#pragma omp parallel
  {
    std::vector<std::uint32_t> keys(cols), hist(std::size_t{1} << kDigitBits);
#pragma omp for schedule(dynamic, 8)
    for (std::int64_t r = 0; r < rows; ++r) {
      std::uint32_t lo, hi;
      row_keys(values + r * cols, cols, keys.data(), &lo, &hi);
      std::uint32_t key;
      if (rank == 0) {
        key = lo;
      } else if (rank == cols - 1) {
        key = hi;
      } else {
        key = select_key(keys.data(), cols, rank, lo, hi, hist);
      }
      out[r] = value_of(key);
    }
  }
}

Eigen::VectorXf percentile(
    const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>&
        values,
    double p) {
  Eigen::VectorXf out(values.rows());
  if (values.rows() == 0) return out;
  if (values.outerStride() == values.cols()) {
    percentile(values.data(), values.rows(), values.cols(), p, out.data());
  } else {
    const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> dense = values;
    percentile(dense.data(), dense.rows(), dense.cols(), p, out.data());
  }
  return out;
}

}  // namespace arapd::geometry
