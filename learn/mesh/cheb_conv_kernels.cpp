#include "learn/mesh/cheb_conv_kernels.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

// The vector types below only cross force-inlined functions with internal linkage, so the
// psABI note about passing 32-byte vectors without AVX does not concern us.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace arapd::learn {
namespace {

using geometry::SimdLevel;
using i64 = std::int64_t;
// 8 float lanes: one AVX2 register, an SSE pair in the default build, the low half of a zmm
// register (with 32 registers) in the AVX-512 build.
using f8 = float __attribute__((vector_size(32)));
using i8 = std::int32_t __attribute__((vector_size(32)));

#define ARAPD_CHEB_INLINE inline __attribute__((always_inline))

ARAPD_CHEB_INLINE f8 load8(const float* p) {
  f8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
ARAPD_CHEB_INLINE void store8(float* p, const f8& v) {
  std::memcpy(p, &v, sizeof v);
}
ARAPD_CHEB_INLINE f8 splat(float a) {
  return f8{a, a, a, a, a, a, a, a};
}
constexpr i64 round8(i64 c) {
  return (c + 7) / 8 * 8;
}

// A per-thread scratch buffer (slot 0..3) of at least `count` floats, kept between calls.
float* scratch(int slot, i64 count) {
  static thread_local std::vector<float> buffers[4];
  std::vector<float>& b = buffers[slot];
  if (static_cast<i64>(b.size()) < count) b.resize(count);
  return b.data();
}

// ---- sparse rows: dst_i = add_i + alpha (L src)_i - sub_i over C channels ----------------------
// src, add and sub (either may be null) share the row stride ld, dst has its own (ldd); dst may
// be add (the same row is read before it is written).

template <int NV>
ARAPD_CHEB_INLINE void sparse_chunk(const CsrView& L, i64 i, i64 c0, float alpha, const float* src,
                                    const float* add, const float* sub, i64 ld, float* dst,
                                    i64 ldd) {
  f8 acc[NV] = {};
  for (int p = L.outer[i]; p < L.outer[i + 1]; ++p) {
    const f8 v = splat(L.values[p]);
    const float* s = src + L.inner[p] * ld + c0;
    for (int u = 0; u < NV; ++u) acc[u] += v * load8(s + 8 * u);
  }
  for (int u = 0; u < NV; ++u) {
    f8 r = splat(alpha) * acc[u];
    if (add) r += load8(add + i * ld + c0 + 8 * u);
    if (sub) r -= load8(sub + i * ld + c0 + 8 * u);
    store8(dst + i * ldd + c0 + 8 * u, r);
  }
}

// The last C - c0 < 8 channels as one vector: reads 8 lanes (the rows of src, add and sub must
// hold them: see padded_ld), stores C - c0.
ARAPD_CHEB_INLINE void sparse_tail(const CsrView& L, i64 i, i64 c0, i64 C, float alpha,
                                   const float* src, const float* add, const float* sub, i64 ld,
                                   float* dst, i64 ldd) {
  f8 acc = {};
  for (int p = L.outer[i]; p < L.outer[i + 1]; ++p)
    acc += splat(L.values[p]) * load8(src + L.inner[p] * ld + c0);
  f8 r = splat(alpha) * acc;
  if (add) r += load8(add + i * ld + c0);
  if (sub) r -= load8(sub + i * ld + c0);
  std::memcpy(dst + i * ldd + c0, &r, sizeof(float) * (C - c0));
}

ARAPD_CHEB_INLINE void sparse_scalar(const CsrView& L, i64 i, i64 c, float alpha, const float* src,
                                     const float* add, const float* sub, i64 ld, float* dst,
                                     i64 ldd) {
  float acc = 0.f;
  for (int p = L.outer[i]; p < L.outer[i + 1]; ++p) acc += L.values[p] * src[L.inner[p] * ld + c];
  float r = alpha * acc;
  if (add) r += add[i * ld + c];
  if (sub) r -= sub[i * ld + c];
  dst[i * ldd + c] = r;
}

// overread: the rows of src, add and sub hold 8 readable floats from every channel chunk
// (scratch buffers with padded_ld), so a tail of C % 8 channels runs as one vector.
ARAPD_CHEB_INLINE void sparse_rows(const CsrView& L, i64 C, float alpha, const float* src,
                                   const float* add, const float* sub, i64 ld, float* dst, i64 ldd,
                                   bool overread) {
  for (i64 i = 0; i < L.rows; ++i) {
    i64 c0 = 0;
    for (; C - c0 >= 32; c0 += 32) sparse_chunk<4>(L, i, c0, alpha, src, add, sub, ld, dst, ldd);
    switch ((C - c0) / 8) {
      case 3:
        sparse_chunk<3>(L, i, c0, alpha, src, add, sub, ld, dst, ldd);
        c0 += 24;
        break;
      case 2:
        sparse_chunk<2>(L, i, c0, alpha, src, add, sub, ld, dst, ldd);
        c0 += 16;
        break;
      case 1:
        sparse_chunk<1>(L, i, c0, alpha, src, add, sub, ld, dst, ldd);
        c0 += 8;
        break;
      default:
        break;
    }
    if (overread && c0 < C)
      sparse_tail(L, i, c0, C, alpha, src, add, sub, ld, dst, ldd);
    else
      for (; c0 < C; ++c0) sparse_scalar(L, i, c0, alpha, src, add, sub, ld, dst, ldd);
  }
}

// Row stride of a scratch buffer of K slots of C channels: room for 8-float reads from the
// last slot (sparse_rows' overread), a multiple of 8.
constexpr i64 padded_ld(i64 K, i64 C) {
  return round8(K * C + 7);
}

// ---- small dense products
// ------------------------------------------------------------------------

// C[r][j0 .. j0 + 8 NV) = init + sum_q A[r][q] B[q][j0 ..] for R rows; columns past p not stored.
template <int R, int NV>
ARAPD_CHEB_INLINE void gemm_nn_tile(i64 m, i64 p, const float* A, i64 lda, const float* B, i64 ldb,
                                    const float* init, float* C, i64 ldc, i64 j0) {
  f8 acc[R][NV];
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = init ? load8(init + j0 + 8 * v) : f8{};
  for (i64 q = 0; q < m; ++q) {
    f8 b[NV];
    for (int v = 0; v < NV; ++v) b[v] = load8(B + q * ldb + j0 + 8 * v);
    for (int r = 0; r < R; ++r) {
      const f8 a = splat(A[r * lda + q]);
      for (int v = 0; v < NV; ++v) acc[r][v] += a * b[v];
    }
  }
  for (int r = 0; r < R; ++r)
    for (int v = 0; v < NV; ++v) {
      const i64 j = j0 + 8 * v;
      if (j + 8 <= p)
        store8(C + r * ldc + j, acc[r][v]);
      else if (j < p)
        std::memcpy(C + r * ldc + j, &acc[r][v], sizeof(float) * (p - j));
    }
}

// C (rows x p, stride ldc) = init + A (rows x m, stride lda) B (m x p): B's rows (and init) hold
// ldb >= round8(p) floats, zero past p.
ARAPD_CHEB_INLINE void gemm_nn(i64 rows, i64 m, i64 p, const float* A, i64 lda, const float* B,
                               i64 ldb, const float* init, float* C, i64 ldc) {
  for (i64 j0 = 0; j0 < p; j0 += 16) {
    i64 r = 0;
    if (p - j0 > 8) {
      for (; r + 4 <= rows; r += 4)
        gemm_nn_tile<4, 2>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      for (; r < rows; ++r)
        gemm_nn_tile<1, 2>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
    } else {
      for (; r + 4 <= rows; r += 4)
        gemm_nn_tile<4, 1>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      for (; r < rows; ++r)
        gemm_nn_tile<1, 1>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
    }
  }
}

template <int R, int NV>
ARAPD_CHEB_INLINE void gemm_tn_tile(i64 rows, const float* A, i64 lda, const float* B, i64 ldb,
                                    float* C, i64 ldc, i64 q0, i64 j0) {
  f8 acc[R][NV] = {};
  for (i64 r = 0; r < rows; ++r) {
    f8 b[NV];
    for (int v = 0; v < NV; ++v) b[v] = load8(B + r * ldb + j0 + 8 * v);
    for (int q = 0; q < R; ++q) {
      const f8 a = splat(A[r * lda + q0 + q]);
      for (int v = 0; v < NV; ++v) acc[q][v] += a * b[v];
    }
  }
  for (int q = 0; q < R; ++q)
    for (int v = 0; v < NV; ++v) store8(C + (q0 + q) * ldc + j0 + 8 * v, acc[q][v]);
}

// C (m x p, stride ldc >= round8(p)) = A^T B for A (rows x m, stride lda) and B (rows x p,
// stride ldb >= round8(p)); the rows are summed in order. Columns p .. round8(p) of C get
// whatever B holds there.
ARAPD_CHEB_INLINE void gemm_tn(i64 rows, i64 m, i64 p, const float* A, i64 lda, const float* B,
                               i64 ldb, float* C, i64 ldc) {
  for (i64 j0 = 0; j0 < p; j0 += 16) {
    i64 q = 0;
    if (p - j0 > 8) {
      for (; q + 4 <= m; q += 4) gemm_tn_tile<4, 2>(rows, A, lda, B, ldb, C, ldc, q, j0);
      for (; q < m; ++q) gemm_tn_tile<1, 2>(rows, A, lda, B, ldb, C, ldc, q, j0);
    } else {
      for (; q + 8 <= m; q += 8) gemm_tn_tile<8, 1>(rows, A, lda, B, ldb, C, ldc, q, j0);
      for (; q < m; ++q) gemm_tn_tile<1, 1>(rows, A, lda, B, ldb, C, ldc, q, j0);
    }
  }
}

// ---- Chebyshev recursions
// ------------------------------------------------------------------------

// Slots k = 1 .. K-1 of E (rows of stride ld >= padded_ld(K, C), slot k at columns
// k C .. (k+1) C) from slot 0:
// X_1 = L X_0, X_k = 2 L X_{k-1} - X_{k-2}.
ARAPD_CHEB_INLINE void chebyshev_expand(const CsrView& L, int K, i64 C, float* E, i64 ld) {
  for (int k = 1; k < K; ++k)
    sparse_rows(L, C, k == 1 ? 1.f : 2.f, E + (k - 1) * C, nullptr,
                k >= 2 ? E + (k - 2) * C : nullptr, ld, E + k * C, ld, true);
}

// dst (stride ldd) = sum_k T_k(L) U_k by Clenshaw's recurrence (U's slots as in
// chebyshev_expand, overwritten by b_k): b_K = b_{K+1} = 0, b_k = U_k + 2 L b_{k+1} - b_{k+2},
// dst = U_0 + L b_1 - b_2.
ARAPD_CHEB_INLINE void clenshaw(const CsrView& L, int K, i64 C, float* U, i64 ld, float* dst,
                                i64 ldd) {
  if (K == 1) {
    for (i64 i = 0; i < L.rows; ++i) std::memcpy(dst + i * ldd, U + i * ld, sizeof(float) * C);
    return;
  }
  for (int k = K - 2; k >= 1; --k)  // b_{K-1} = U_{K-1} as it stands
    sparse_rows(L, C, 2.f, U + (k + 1) * C, U + k * C, k + 2 <= K - 1 ? U + (k + 2) * C : nullptr,
                ld, U + k * C, ld, true);
  sparse_rows(L, C, 1.f, U + C, U, K >= 3 ? U + 2 * C : nullptr, ld, dst, ldd, true);
}

// ---- ELU (alpha = 1)
// -------------------------------------------------------------------------------

// exp(x) - 1 for x <= 0 (larger lanes are clamped to 0, smaller ones to -87): Cephes' expf
// (x = n ln 2 + r, e^r = 1 + r + r^2 p(r) with a degree-5 p), as 2^n (r + r^2 p) + (2^n - 1),
// which keeps the digits of small |x| that e^x - 1 would cancel (n = 0 there).
ARAPD_CHEB_INLINE f8 expm1_nonpositive(const f8& in) {
  f8 x = in;
  x = x > splat(0.f) ? splat(0.f) : x;
  x = x < splat(-87.f) ? splat(-87.f) : x;
  const f8 magic = splat(12582912.f);  // 1.5 * 2^23: adding it rounds to an integer
  const f8 n = (x * splat(1.44269504088896341f) + magic) - magic;
  const f8 r = (x - n * splat(0.693359375f)) - n * splat(-2.12194440e-4f);
  f8 p = splat(1.9875691500e-4f);
  p = p * r + splat(1.3981999507e-3f);
  p = p * r + splat(8.3334519073e-3f);
  p = p * r + splat(4.1665795894e-2f);
  p = p * r + splat(1.6666665459e-1f);
  p = p * r + splat(5.0000001201e-1f);
  const i8 bits = (__builtin_convertvector(n, i8) + 127) << 23;
  f8 scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return scale * (p * r * r + r) + (scale - splat(1.f));
}

// y = ELU(s) elementwise (y may be s).
ARAPD_CHEB_INLINE void elu(const float* s, float* y, i64 count) {
  i64 i = 0;
  for (; i + 8 <= count; i += 8) {
    const f8 v = load8(s + i);
    const f8 e = expm1_nonpositive(v);
    store8(y + i, v > splat(0.f) ? v : e);
  }
  for (; i < count; ++i) y[i] = s[i] > 0.f ? s[i] : std::expm1(s[i]);
}

// g = dy ELU'(s) = dy (s > 0 ? 1 : exp(s)) for one row of C values.
ARAPD_CHEB_INLINE void elu_gradient(const float* dy, const float* s, float* g, i64 C) {
  i64 c = 0;
  for (; c + 8 <= C; c += 8) {
    const f8 v = load8(s + c);
    store8(g + c,
           load8(dy + c) * (v > splat(0.f) ? splat(1.f) : expm1_nonpositive(v) + splat(1.f)));
  }
  for (; c < C; ++c) g[c] = dy[c] * (s[c] > 0.f ? 1.f : std::exp(s[c]));
}

// ---- per-shape work
// --------------------------------------------------------------------------------

struct ForwardWork {
  ChebConvDims d;
  CsrView L;
  const float* x;
  bool input_path;  // C_in <= C_out: recursion on x; else Clenshaw on x W_k
  const float*
      w;  // input path: [W_0; ..; W_{K-1}] (K C_in x ldw); else [W_0 .. W_{K-1}] (C_in x ldw)
  i64 ldw;
  const float* init;  // bias (input path), [bias, 0, ..] (Clenshaw), ldw floats
  bool elu;
  float* y;
  float* pre;  // ELU only: the pre-activation s, or null
};

ARAPD_CHEB_INLINE void forward_shape(const ForwardWork& w, i64 b) {
  const ChebConvDims& d = w.d;
  const float* x = w.x + b * d.n * d.c_in;
  float* y_out = w.y + b * d.n * d.c_out;
  // With ELU the products write s (into `pre` when kept), then y = ELU(s).
  float* y = w.elu && w.pre ? w.pre + b * d.n * d.c_out : y_out;
  if (w.input_path) {
    const i64 ld = padded_ld(d.K, d.c_in);
    float* E = scratch(0, d.n * ld);
    for (i64 i = 0; i < d.n; ++i) std::memcpy(E + i * ld, x + i * d.c_in, sizeof(float) * d.c_in);
    chebyshev_expand(w.L, d.K, d.c_in, E, ld);
    gemm_nn(d.n, d.K * d.c_in, d.c_out, E, ld, w.w, w.ldw, w.init, y, d.c_out);
  } else {
    float* U = scratch(0, d.n * w.ldw);
    gemm_nn(d.n, d.c_in, d.K * d.c_out, x, d.c_in, w.w, w.ldw, w.init, U, w.ldw);
    clenshaw(w.L, d.K, d.c_out, U, w.ldw, y, d.c_out);
  }
  if (w.elu) elu(y, y_out, d.n * d.c_out);
}

struct BackwardWork {
  ChebConvDims d;
  CsrView L;
  const float* x;
  const float* pre;  // ELU only: the forward's pre-activation s
  bool elu;
  const float* dy;
  float* dx;         // null: not needed
  bool output_path;  // recursion on g (C_out channels); else on x (C_in channels)
  const float* wt;   // output path: W_k^T stacked (K C_out x ldwt); else [W_k^T ..] (C_out x ldwt)
  i64 ldwt;
  float* dw_partial;  // per shape: output path C_in x ldg_k, else K C_in x round8(C_out)
  i64 dw_stride;
  float* db_partial;  // per shape: C_out
};

// g = dy ELU'(s) into columns 0 .. C_out of G (stride ldg), columns used .. ldg zeroed, and
// g's column sums into db.
ARAPD_CHEB_INLINE void output_gradient(const BackwardWork& w, i64 b, float* G, i64 ldg, i64 used) {
  const ChebConvDims& d = w.d;
  const float* dy = w.dy + b * d.n * d.c_out;
  const float* s = w.elu ? w.pre + b * d.n * d.c_out : nullptr;
  float* db = w.db_partial + b * d.c_out;
  std::fill(db, db + d.c_out, 0.f);
  for (i64 i = 0; i < d.n; ++i) {
    float* g = G + i * ldg;
    if (w.elu) {
      elu_gradient(dy + i * d.c_out, s + i * d.c_out, g, d.c_out);
    } else {
      std::memcpy(g, dy + i * d.c_out, sizeof(float) * d.c_out);
    }
    for (i64 c = 0; c < d.c_out; ++c) db[c] += g[c];
    for (i64 c = used; c < ldg; ++c) g[c] = 0.f;
  }
}

ARAPD_CHEB_INLINE void backward_shape(const BackwardWork& w, i64 b) {
  const ChebConvDims& d = w.d;
  const float* x = w.x + b * d.n * d.c_in;
  float* dx = w.dx ? w.dx + b * d.n * d.c_in : nullptr;
  float* dw = w.dw_partial + b * w.dw_stride;
  if (w.output_path) {
    // G_k = T_k(L) g; dW_k = x^T G_k (as [dW_0 .. dW_{K-1}], C_in x K C_out); dx = sum G_k W_k^T.
    const i64 p = d.K * d.c_out, ldg = padded_ld(d.K, d.c_out);
    float* G = scratch(0, d.n * ldg);
    output_gradient(w, b, G, ldg, p);
    chebyshev_expand(w.L, d.K, d.c_out, G, ldg);
    gemm_tn(d.n, d.c_in, p, x, d.c_in, G, ldg, dw, ldg);
    if (dx) gemm_nn(d.n, p, d.c_in, G, ldg, w.wt, w.ldwt, nullptr, dx, d.c_in);
  } else {
    // X_k = T_k(L) x; dW = [X_0 .. X_{K-1}]^T g; dx = sum_k T_k(L) (g W_k^T) by Clenshaw.
    const i64 ldg = round8(d.c_out), m = d.K * d.c_in, ld = padded_ld(d.K, d.c_in);
    float* g = scratch(1, d.n * ldg);
    output_gradient(w, b, g, ldg, d.c_out);
    float* E = scratch(0, d.n * ld);
    for (i64 i = 0; i < d.n; ++i) std::memcpy(E + i * ld, x + i * d.c_in, sizeof(float) * d.c_in);
    chebyshev_expand(w.L, d.K, d.c_in, E, ld);
    gemm_tn(d.n, m, d.c_out, E, ld, g, ldg, dw, ldg);
    if (dx) {
      float* V = scratch(2, d.n * ld);
      gemm_nn(d.n, d.c_out, m, g, ldg, w.wt, w.ldwt, nullptr, V, ld);
      clenshaw(w.L, d.K, d.c_in, V, ld, dx, d.c_in);
    }
  }
}

struct PoolWork {
  CsrView M;
  i64 channels;
  const float* x;
  float* y;
};

ARAPD_CHEB_INLINE void pool_shape(const PoolWork& w, i64 b) {
  sparse_rows(w.M, w.channels, 1.f, w.x + b * w.M.cols * w.channels, nullptr, nullptr, w.channels,
              w.y + b * w.M.rows * w.channels, w.channels, false);
}

// One entry point per instruction set, each looping over a contiguous range of shapes.
#define ARAPD_CHEB_TARGETS(Work, shape_fn)                                                  \
  __attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma"))) void shape_fn##_avx512( \
      const Work& w, i64 b0, i64 b1) {                                                      \
    for (i64 b = b0; b < b1; ++b) shape_fn(w, b);                                           \
  }                                                                                         \
  __attribute__((target("avx2,fma"))) void shape_fn##_avx2(const Work& w, i64 b0, i64 b1) { \
    for (i64 b = b0; b < b1; ++b) shape_fn(w, b);                                           \
  }                                                                                         \
  void shape_fn##_default(const Work& w, i64 b0, i64 b1) {                                  \
    for (i64 b = b0; b < b1; ++b) shape_fn(w, b);                                           \
  }

ARAPD_CHEB_TARGETS(ForwardWork, forward_shape)
ARAPD_CHEB_TARGETS(BackwardWork, backward_shape)
ARAPD_CHEB_TARGETS(PoolWork, pool_shape)

// Below this many floating-point operations per call the shapes run on one thread: waking a
// second one costs more than it saves (measured on the 2-core VMs, docs/benchmarks.md).
constexpr double kParallelFlops = 2e6;

template <class Work>
using RangeFn = void (*)(const Work&, i64, i64);

// Runs shapes [0, batch) in contiguous per-thread ranges (a fixed split: every shape's result is
// independent of the thread count) at the chosen instruction set.
template <class Work>
void run_batch(const Work& w, i64 batch, double flops, SimdLevel simd, RangeFn<Work> avx512,
               RangeFn<Work> avx2, RangeFn<Work> generic) {
  const RangeFn<Work> fn = simd == SimdLevel::kAvx512 ? avx512
                           : simd == SimdLevel::kAvx2 ? avx2
                                                      : generic;
  const bool parallel = batch > 1 && flops >= kParallelFlops && omp_get_max_threads() > 1;
#pragma omp parallel if (parallel)
  {
    const i64 threads = omp_get_num_threads(), id = omp_get_thread_num();
    const i64 b0 = batch * id / threads, b1 = batch * (id + 1) / threads;
    if (b1 > b0) fn(w, b0, b1);
  }
}

double conv_flops(const ChebConvDims& d, const CsrView& L) {
  const double nnz = L.rows > 0 ? L.outer[L.rows] : 0;
  return 2.0 * d.batch *
         (double(d.n) * d.K * d.c_in * d.c_out + (d.K - 1) * nnz * std::min(d.c_in, d.c_out));
}

}  // namespace

void cheb_conv_forward(const ChebConvDims& d, const CsrView& L, const float* x, const float* weight,
                       const float* bias, bool elu, float* y, float* pre, SimdLevel simd) {
  if (d.batch == 0 || d.n == 0 || d.c_out == 0) return;
  ForwardWork w{d, L, x, d.c_in <= d.c_out, nullptr, 0, nullptr, elu, y, pre};
  std::vector<float> packed, init;
  const i64 K = d.K, ci = d.c_in, co = d.c_out;
  if (w.input_path) {
    w.ldw = round8(co);
    packed.assign(K * ci * w.ldw, 0.f);
    for (i64 kc = 0; kc < K * ci; ++kc)
      std::copy_n(weight + kc * co, co, packed.data() + kc * w.ldw);
    init.assign(w.ldw, 0.f);
    std::copy_n(bias, co, init.data());
  } else {
    w.ldw = padded_ld(K, co);  // also U's row stride
    packed.assign(ci * w.ldw, 0.f);
    for (i64 k = 0; k < K; ++k)
      for (i64 c = 0; c < ci; ++c)
        std::copy_n(weight + (k * ci + c) * co, co, packed.data() + c * w.ldw + k * co);
    init.assign(w.ldw, 0.f);
    std::copy_n(bias, co, init.data());
  }
  w.w = packed.data();
  w.init = init.data();
  run_batch<ForwardWork>(w, d.batch, conv_flops(d, L), simd, forward_shape_avx512,
                         forward_shape_avx2, forward_shape_default);
}

void cheb_conv_backward(const ChebConvDims& d, const CsrView& L, const float* x,
                        const float* weight, const float* pre, bool elu, const float* dy, float* dx,
                        float* dweight, float* dbias, SimdLevel simd) {
  const i64 K = d.K, ci = d.c_in, co = d.c_out;
  std::fill(dweight, dweight + K * ci * co, 0.f);
  std::fill(dbias, dbias + co, 0.f);
  if (d.batch == 0 || d.n == 0) {
    if (dx) std::fill(dx, dx + d.batch * d.n * ci, 0.f);
    return;
  }
  // Sparse channels of each way: C_out once, or C_in for X_k (and again for dx's Clenshaw).
  const bool output_path = co <= ci * (dx ? 2 : 1);
  BackwardWork w{d,       L, x,      elu ? pre : nullptr, elu, dy, dx, output_path, nullptr, 0,
                 nullptr, 0, nullptr};
  std::vector<float> packed;
  if (output_path) {
    w.ldwt = round8(ci);
    packed.assign(K * co * w.ldwt, 0.f);
    for (i64 k = 0; k < K; ++k)
      for (i64 c = 0; c < ci; ++c)
        for (i64 o = 0; o < co; ++o)
          packed[(k * co + o) * w.ldwt + c] = weight[(k * ci + c) * co + o];
    w.dw_stride = ci * padded_ld(K, co);
  } else {
    w.ldwt = round8(K * ci);
    packed.assign(co * w.ldwt, 0.f);
    for (i64 k = 0; k < K; ++k)
      for (i64 c = 0; c < ci; ++c)
        for (i64 o = 0; o < co; ++o)
          packed[o * w.ldwt + k * ci + c] = weight[(k * ci + c) * co + o];
    w.dw_stride = K * ci * round8(co);
  }
  w.wt = packed.data();
  std::vector<float> dw_partial(d.batch * w.dw_stride), db_partial(d.batch * co);
  w.dw_partial = dw_partial.data();
  w.db_partial = db_partial.data();
  const double flops = conv_flops(d, L) * (dx ? 2.0 : 1.0);
  run_batch<BackwardWork>(w, d.batch, flops, simd, backward_shape_avx512, backward_shape_avx2,
                          backward_shape_default);
  // The per-shape partial sums, added in batch order.
  for (i64 b = 0; b < d.batch; ++b) {
    const float* p = dw_partial.data() + b * w.dw_stride;
    if (output_path) {
      const i64 ldg = padded_ld(K, co);
      for (i64 k = 0; k < K; ++k)
        for (i64 c = 0; c < ci; ++c)
          for (i64 o = 0; o < co; ++o) dweight[(k * ci + c) * co + o] += p[c * ldg + k * co + o];
    } else {
      const i64 ldg = round8(co);
      for (i64 kc = 0; kc < K * ci; ++kc)
        for (i64 o = 0; o < co; ++o) dweight[kc * co + o] += p[kc * ldg + o];
    }
    for (i64 o = 0; o < co; ++o) dbias[o] += db_partial[b * co + o];
  }
}

void sparse_pool(const CsrView& M, std::int64_t batch, std::int64_t channels, const float* x,
                 float* y, SimdLevel simd) {
  if (batch == 0 || M.rows == 0 || channels == 0) return;
  const PoolWork w{M, channels, x, y};
  const double flops = 2.0 * batch * channels * (M.rows > 0 ? M.outer[M.rows] : 0);
  run_batch<PoolWork>(w, batch, flops, simd, pool_shape_avx512, pool_shape_avx2,
                      pool_shape_default);
}

}  // namespace arapd::learn
