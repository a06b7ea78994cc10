#include "learn/implicit/implicit_decoder_kernels.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

// The vector types below only cross force-inlined functions with internal linkage, so the
// psABI note about passing 32- or 64-byte vectors without AVX does not concern us.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace arapd::learn {
namespace {

using geometry::SimdLevel;
using i64 = std::int64_t;
// 16 float lanes, one point each: a zmm register in the AVX-512 build, two ymm in the AVX2 one,
// four xmm in the default one. Only arithmetic and bitwise operations (no selects, which GCC
// lowers to scalar code for this width without AVX-512).
// L float lanes, one point each: 16 (a zmm register) in the AVX-512 build, 8 (a ymm register)
// in the AVX2 one and 4 (an xmm register) in the default one (GCC splits a 16-lane vector's
// bitwise and conversion operations badly without AVX-512: 16 lanes under AVX2 measured 1.0e4
// points/s, 8 lanes 7.9e4). Only arithmetic and bitwise operations (no selects).
template <int L>
struct Lanes {
  typedef float F __attribute__((vector_size(4 * L)));
  typedef std::int32_t I __attribute__((vector_size(4 * L)));
};

#define ARAPD_IMPLICIT_INLINE inline __attribute__((always_inline))

template <int L>
ARAPD_IMPLICIT_INLINE typename Lanes<L>::F load(const float* p) {
  typename Lanes<L>::F v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
ARAPD_IMPLICIT_INLINE void store(float* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}
template <int L>
ARAPD_IMPLICIT_INLINE typename Lanes<L>::F splat(float a) {
  return typename Lanes<L>::F{} + a;
}

// exp(-t) for t >= 0 (t above 87 gives ~1e-38): t = n ln 2 + r, |r| <= ln 2 / 2, 2^-n from the
// exponent bits and exp(-r) by its degree-7 Taylor polynomial (relative error < 1e-8).
template <int L>
ARAPD_IMPLICIT_INLINE typename Lanes<L>::F exp_negative(typename Lanes<L>::F t) {
  using F = typename Lanes<L>::F;
  using I = typename Lanes<L>::I;
  const F cap = splat<L>(87.0f);
  t = t - (t - cap + (F)((I)(t - cap) & 0x7fffffff)) * 0.5f;       // min(t, 87) without selects
  const I n = __builtin_convertvector(t * 1.44269504f + 0.5f, I);  // round(t / ln 2), t >= 0
  const F nf = __builtin_convertvector(n, F);
  const F r = (nf * 0.693145752f - t) + nf * 1.42860677e-6f;  // n ln 2 - t, ln 2 split in two
  F p = splat<L>(1.0f / 5040.0f);
  p = p * r + 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  return p * (F)((127 - n) << 23);
}

// log1p(u) for u in [0, 1]: 2 atanh(s), s = u / (2 + u) in [0, 1/3], by its odd series to s^13
// (relative error < 2e-8).
template <int L>
ARAPD_IMPLICIT_INLINE typename Lanes<L>::F log1p_unit(typename Lanes<L>::F u) {
  using F = typename Lanes<L>::F;
  const F s = u / (u + 2.0f);
  const F s2 = s * s;
  F p = splat<L>(1.0f / 13.0f);
  p = p * s2 + 1.0f / 11.0f;
  p = p * s2 + 1.0f / 9.0f;
  p = p * s2 + 1.0f / 7.0f;
  p = p * s2 + 1.0f / 5.0f;
  p = p * s2 + 1.0f / 3.0f;
  p = p * s2 + 1.0f;
  return 2.0f * s * p;
}

// Softplus(beta): max(x, 0) + log1p(exp(-beta |x|)) / beta.
template <int L>
ARAPD_IMPLICIT_INLINE typename Lanes<L>::F softplus(typename Lanes<L>::F x, float beta) {
  using F = typename Lanes<L>::F;
  using I = typename Lanes<L>::I;
  const F a = (F)((I)x & 0x7fffffff);
  return (x + a) * 0.5f + log1p_unit<L>(exp_negative<L>(a * beta)) * (1.0f / beta);
}

// Per-thread scratch (slot 0..2) of at least `count` floats.
float* scratch(int slot, i64 count) {
  static thread_local std::vector<float> buffers[3];
  std::vector<float>& b = buffers[slot];
  if (static_cast<i64>(b.size()) < count) b.resize(static_cast<std::size_t>(count));
  return b.data();
}

// out[j] = bias[j] + W[j] . in (+ X[j] . x) for rows j0 .. j0 + R of a layer, NB vectors of
// points: in is [k][NB * 16] channel-major.
template <int L, int R, int NB>
ARAPD_IMPLICIT_INLINE void dense_rows(const float* W, int in_width, const float* bias,
                                      const float* X, const float* x, const float* in, int j0,
                                      float* out) {
  using F = typename Lanes<L>::F;
  F acc[R][NB];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NB; ++v) acc[r][v] = splat<L>(bias[j0 + r]);
  for (int k = 0; k < in_width; ++k) {
    F h[NB];
    for (int v = 0; v < NB; ++v) h[v] = load<L>(in + (k * NB + v) * L);
    for (int r = 0; r < R; ++r) {
      const F w = splat<L>(W[(j0 + r) * i64(in_width) + k]);
      for (int v = 0; v < NB; ++v) acc[r][v] += w * h[v];
    }
  }
  if (X) {
    for (int c = 0; c < 3; ++c) {
      F xc[NB];
      for (int v = 0; v < NB; ++v) xc[v] = load<L>(x + (c * NB + v) * L);
      for (int r = 0; r < R; ++r) {
        const F w = splat<L>(X[(j0 + r) * 3 + c]);
        for (int v = 0; v < NB; ++v) acc[r][v] += w * xc[v];
      }
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NB; ++v) store(out + ((j0 + r) * NB + v) * L, acc[r][v]);
}

// One block of NB * L points, x channel-major [3][NB * L], into values (NB * L).
template <int L, int NB>
ARAPD_IMPLICIT_INLINE void forward_block(const PackedDecoder& d, const float* x, float* h,
                                         float* h2, float* values) {
  const int w = d.width;
  const float beta = static_cast<float>(d.beta);
  for (int j = 0; j < w; ++j) {
    for (int v = 0; v < NB; ++v) {
      typename Lanes<L>::F pre = splat<L>(d.first_bias[j]);
      for (int c = 0; c < 3; ++c) pre += d.first_x[j * 3 + c] * load<L>(x + (c * NB + v) * L);
      store(h + (j * NB + v) * L, softplus<L>(pre, beta));
    }
  }
  for (int l = 1; l < d.layers; ++l) {
    const float* W = d.weight[std::size_t(l)].data();
    const float* b = d.bias[std::size_t(l)].data();
    const float* X = d.skip > 0 && l == d.skip ? d.skip_x.data() : nullptr;
    int j = 0;
    for (; j + 4 <= w; j += 4) dense_rows<L, 4, NB>(W, w, b, X, x, h, j, h2);
    for (; j < w; ++j) dense_rows<L, 1, NB>(W, w, b, X, x, h, j, h2);
    for (i64 k = 0; k < i64(w) * NB; ++k) store(h2 + k * L, softplus<L>(load<L>(h2 + k * L), beta));
    std::swap(h, h2);
  }
  for (int v = 0; v < NB; ++v) {
    typename Lanes<L>::F g = splat<L>(d.out_bias);
    for (int k = 0; k < w; ++k) g += d.out_weight[std::size_t(k)] * load<L>(h + (k * NB + v) * L);
    store(values + v * L, g);
  }
}

struct Work {
  const PackedDecoder& d;
  const double* points;
  i64 n, stride;
  float* values;
};

// Points [b0 * B, b1 * B) in blocks of B = NB * L (the last one padded with its last point).
template <int L, int NB>
ARAPD_IMPLICIT_INLINE void forward_range(const Work& w, i64 b0, i64 b1) {
  constexpr int B = NB * L;
  float* x = scratch(0, 3 * B);
  float* h = scratch(1, i64(w.d.width) * B);
  float* h2 = scratch(2, i64(w.d.width) * B);
  float out[B];
  for (i64 block = b0; block < b1; ++block) {
    const i64 p0 = block * B;
    for (int q = 0; q < B; ++q) {
      const i64 p = std::min(p0 + q, w.n - 1);
      for (int c = 0; c < 3; ++c)
        x[(c * NB + q / L) * L + q % L] = float(w.points[p * w.stride + c]);
    }
    forward_block<L, NB>(w.d, x, h, h2, out);
    const i64 count = std::min<i64>(B, w.n - p0);
    std::memcpy(w.values + p0, out, sizeof(float) * std::size_t(count));
  }
}

// Points per block: AVX-512 two zmm vectors and AVX2 four ymm ones (32 points), the default two
// 4-lane xmm vectors (8 points): 8 or 16 accumulators of 4 rows, within the register file
// (SSE2's 16 xmm registers spill with more: 4.3e3 points/s at 32 points, measured).
int block_points(SimdLevel simd) {
  return simd == SimdLevel::kDefault ? 8 : 32;
}
__attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma"))) void forward_avx512(const Work& w,
                                                                                      i64 b0,
                                                                                      i64 b1) {
  forward_range<16, 2>(w, b0, b1);
}
__attribute__((target("avx2,fma"))) void forward_avx2(const Work& w, i64 b0, i64 b1) {
  forward_range<8, 4>(w, b0, b1);
}
void forward_default(const Work& w, i64 b0, i64 b1) {
  forward_range<4, 2>(w, b0, b1);
}

}  // namespace

void implicit_decoder_forward(const PackedDecoder& decoder, const double* points, std::int64_t n,
                              std::int64_t stride, float* values, SimdLevel simd, int threads) {
  if (n <= 0) return;
  const Work w{decoder, points, n, stride, values};
  const i64 blocks = (n + block_points(simd) - 1) / block_points(simd);
  void (*fn)(const Work&, i64, i64) = simd == SimdLevel::kAvx512 ? forward_avx512
                                      : simd == SimdLevel::kAvx2 ? forward_avx2
                                                                 : forward_default;
  // A block is ~layers * width^2 * 2 * B flops: a few hundred blocks keep two threads busy.
  const int team = threads > 0 ? threads : omp_get_max_threads();
  const bool parallel = blocks >= 64 && team > 1;
#pragma omp parallel if (parallel) num_threads(team)
  {
    const i64 threads = omp_get_num_threads(), id = omp_get_thread_num();
    const i64 b0 = blocks * id / threads, b1 = blocks * (id + 1) / threads;
    if (b1 > b0) fn(w, b0, b1);
  }
}

}  // namespace arapd::learn
