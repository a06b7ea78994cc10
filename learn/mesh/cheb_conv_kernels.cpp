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
  for (i64 j0 = 0; j0 < p;) {
    const i64 left = p - j0;
    i64 r = 0;
    if (left > 16 && left <= 24) {  // e.g. K 6 x 3 channels: one pass of 24 columns
      for (; r + 4 <= rows; r += 4)
        gemm_nn_tile<4, 3>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      for (; r < rows; ++r)
        gemm_nn_tile<1, 3>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      j0 += 24;
    } else if (left > 8) {
      for (; r + 4 <= rows; r += 4)
        gemm_nn_tile<4, 2>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      for (; r < rows; ++r)
        gemm_nn_tile<1, 2>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      j0 += 16;
    } else {
      for (; r + 4 <= rows; r += 4)
        gemm_nn_tile<4, 1>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      for (; r < rows; ++r)
        gemm_nn_tile<1, 1>(m, p, A + r * lda, lda, B, ldb, init, C + r * ldc, ldc, j0);
      j0 += 8;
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
  ChebResampling r;
  const float* x;
  bool input_path;  // C_in <= C_out: recursion on x; else Clenshaw on x W_k (always with r.up)
  const float*
      w;  // input path: [W_0; ..; W_{K-1}] (K C_in x ldw); else [W_0 .. W_{K-1}] (C_in x ldw)
  i64 ldw;
  const float* init;  // bias (input path), [bias, 0, ..] (Clenshaw), ldw floats; null with r.up
  const float* bias;  // C_out
  bool elu;
  float* y;
  float* pre;  // ELU only: the pre-activation s, or null
};

// Rows of x and of y per shape under a resampling.
ARAPD_CHEB_INLINE i64 input_rows(const ChebConvDims& d, const ChebResampling& r) {
  return r.up ? r.up->cols : d.n;
}
ARAPD_CHEB_INLINE i64 output_rows(const ChebConvDims& d, const ChebResampling& r) {
  return r.keep ? r.kept : d.n;
}

// dst row i (stride ld) = src row keep[i] (stride ld), `count` floats, for i < kept.
ARAPD_CHEB_INLINE void gather_rows(const ChebResampling& r, i64 count, const float* src, i64 ld,
                                   float* dst) {
  for (i64 i = 0; i < r.kept; ++i)
    std::memcpy(dst + i * ld, src + static_cast<i64>(r.keep[i]) * ld, sizeof(float) * count);
}

ARAPD_CHEB_INLINE void forward_shape(const ForwardWork& w, i64 b) {
  const ChebConvDims& d = w.d;
  const i64 x_rows = input_rows(d, w.r), y_rows = output_rows(d, w.r);
  const float* x = w.x + b * x_rows * d.c_in;
  float* y_out = w.y + b * y_rows * d.c_out;
  // With ELU the products write s (into `pre` when kept), then y = ELU(s).
  float* y = w.elu && w.pre ? w.pre + b * y_rows * d.c_out : y_out;
  if (w.r.up) {
    // V = x [W_0 .. W_{K-1}] on the m coarse rows, U V on the n fine ones, Clenshaw, the bias.
    float* V = scratch(1, x_rows * w.ldw);
    gemm_nn(x_rows, d.c_in, d.K * d.c_out, x, d.c_in, w.w, w.ldw, nullptr, V, w.ldw);
    float* U = scratch(0, d.n * w.ldw);
    sparse_rows(*w.r.up, d.K * d.c_out, 1.f, V, nullptr, nullptr, w.ldw, U, w.ldw, true);
    clenshaw(w.L, d.K, d.c_out, U, w.ldw, y, d.c_out);
    for (i64 i = 0; i < d.n; ++i)
      for (i64 c = 0; c < d.c_out; ++c) y[i * d.c_out + c] += w.bias[c];
  } else if (w.input_path) {
    const i64 ld = padded_ld(d.K, d.c_in);
    float* E = scratch(0, d.n * ld);
    for (i64 i = 0; i < d.n; ++i) std::memcpy(E + i * ld, x + i * d.c_in, sizeof(float) * d.c_in);
    chebyshev_expand(w.L, d.K, d.c_in, E, ld);
    const float* A = E;
    if (w.r.keep) {  // the dense product on the kept rows only
      float* kept = scratch(1, w.r.kept * ld);
      gather_rows(w.r, d.K * d.c_in, E, ld, kept);
      A = kept;
    }
    gemm_nn(y_rows, d.K * d.c_in, d.c_out, A, ld, w.w, w.ldw, w.init, y, d.c_out);
  } else {
    float* U = scratch(0, d.n * w.ldw);
    gemm_nn(d.n, d.c_in, d.K * d.c_out, x, d.c_in, w.w, w.ldw, w.init, U, w.ldw);
    if (w.r.keep) {
      float* full = scratch(1, d.n * d.c_out);
      clenshaw(w.L, d.K, d.c_out, U, w.ldw, full, d.c_out);
      gather_rows(w.r, d.c_out, full, d.c_out, y);
    } else {
      clenshaw(w.L, d.K, d.c_out, U, w.ldw, y, d.c_out);
    }
  }
  if (w.elu) elu(y, y_out, y_rows * d.c_out);
}

struct BackwardWork {
  ChebConvDims d;
  CsrView L;
  ChebResampling r;
  const float* x;
  const float* pre;  // ELU only: the forward's pre-activation s
  bool elu;
  const float* dy;
  float* dx;         // null: not needed
  bool output_path;  // recursion on g (C_out channels; always with r.up); else on x (C_in;
                     // always with r.keep)
  const float* wt;   // output path: W_k^T stacked (K C_out x ldwt); else [W_k^T ..] (C_out x ldwt)
  i64 ldwt;
  float* dw_partial;  // per shape: output path C_in x ldg_k, else K C_in x round8(C_out)
  i64 dw_stride;
  float* db_partial;  // per shape: C_out
};

// g = dy ELU'(s) into columns 0 .. C_out of G (stride ldg; y's rows), columns used .. ldg
// zeroed, and g's column sums into db.
ARAPD_CHEB_INLINE void output_gradient(const BackwardWork& w, i64 b, float* G, i64 ldg, i64 used) {
  const ChebConvDims& d = w.d;
  const i64 rows = output_rows(d, w.r);
  const float* dy = w.dy + b * rows * d.c_out;
  const float* s = w.elu ? w.pre + b * rows * d.c_out : nullptr;
  float* db = w.db_partial + b * d.c_out;
  std::fill(db, db + d.c_out, 0.f);
  for (i64 i = 0; i < rows; ++i) {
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

// V (n rows, stride ld) = g W_k^T (m = K C_in columns) for dx's Clenshaw: on all rows, or with
// r.keep computed on the kept rows (into tmp, kept x ld) and scattered, zero elsewhere; a row
// kept twice gets both gradients.
ARAPD_CHEB_INLINE void input_terms(const BackwardWork& w, const float* g, i64 ldg, i64 m, i64 ld,
                                   float* tmp, float* V) {
  const ChebConvDims& d = w.d;
  if (!w.r.keep) {
    gemm_nn(d.n, d.c_out, m, g, ldg, w.wt, w.ldwt, nullptr, V, ld);
    return;
  }
  gemm_nn(w.r.kept, d.c_out, m, g, ldg, w.wt, w.ldwt, nullptr, tmp, ld);
  std::fill(V, V + d.n * ld, 0.f);
  for (i64 j = 0; j < w.r.kept; ++j) {
    float* v = V + static_cast<i64>(w.r.keep[j]) * ld;
    for (i64 q = 0; q < m; ++q) v[q] += tmp[j * ld + q];
  }
}

ARAPD_CHEB_INLINE void backward_shape(const BackwardWork& w, i64 b) {
  const ChebConvDims& d = w.d;
  const i64 x_rows = input_rows(d, w.r), y_rows = output_rows(d, w.r);
  const float* x = w.x + b * x_rows * d.c_in;
  float* dx = w.dx ? w.dx + b * x_rows * d.c_in : nullptr;
  float* dw = w.dw_partial + b * w.dw_stride;
  if (w.r.up) {
    // G_k = T_k(L) g on the fine rows, H = U^T [G_0 .. G_{K-1}] on the coarse ones; then as
    // below on H: dW_k = x^T H_k, dx = sum_k H_k W_k^T.
    const i64 p = d.K * d.c_out, ldg = padded_ld(d.K, d.c_out);
    float* G = scratch(0, d.n * ldg);
    output_gradient(w, b, G, ldg, p);
    chebyshev_expand(w.L, d.K, d.c_out, G, ldg);
    float* H = scratch(1, x_rows * ldg);
    sparse_rows(*w.r.up_t, p, 1.f, G, nullptr, nullptr, ldg, H, ldg, true);
    for (i64 i = 0; i < x_rows; ++i) std::fill(H + i * ldg + p, H + (i + 1) * ldg, 0.f);
    gemm_tn(x_rows, d.c_in, p, x, d.c_in, H, ldg, dw, ldg);
    if (dx) gemm_nn(x_rows, p, d.c_in, H, ldg, w.wt, w.ldwt, nullptr, dx, d.c_in);
  } else if (w.output_path) {
    // G_k = T_k(L) g; dW_k = x^T G_k (as [dW_0 .. dW_{K-1}], C_in x K C_out); dx = sum G_k W_k^T.
    const i64 p = d.K * d.c_out, ldg = padded_ld(d.K, d.c_out);
    float* G = scratch(0, d.n * ldg);
    output_gradient(w, b, G, ldg, p);
    chebyshev_expand(w.L, d.K, d.c_out, G, ldg);
    gemm_tn(d.n, d.c_in, p, x, d.c_in, G, ldg, dw, ldg);
    if (dx) gemm_nn(d.n, p, d.c_in, G, ldg, w.wt, w.ldwt, nullptr, dx, d.c_in);
  } else {
    // X_k = T_k(L) x; dW = [X_0 .. X_{K-1}]^T g; dx = sum_k T_k(L) (g W_k^T) by Clenshaw.
    // With r.keep, g lives on the kept rows: the dense products run there, and g W_k^T is
    // scattered to the full rows (zero elsewhere) before Clenshaw.
    const i64 ldg = round8(d.c_out), m = d.K * d.c_in, ld = padded_ld(d.K, d.c_in);
    float* g = scratch(1, y_rows * ldg);
    output_gradient(w, b, g, ldg, d.c_out);
    float* E = scratch(0, d.n * ld);
    for (i64 i = 0; i < d.n; ++i) std::memcpy(E + i * ld, x + i * d.c_in, sizeof(float) * d.c_in);
    chebyshev_expand(w.L, d.K, d.c_in, E, ld);
    float* kept = w.r.keep ? scratch(3, w.r.kept * ld) : nullptr;
    if (kept) gather_rows(w.r, m, E, ld, kept);
    gemm_tn(y_rows, m, d.c_out, kept ? kept : E, ld, g, ldg, dw, ldg);
    if (dx) {
      float* V = scratch(2, d.n * ld);
      input_terms(w, g, ldg, m, ld, kept, V);
      clenshaw(w.L, d.K, d.c_in, V, ld, dx, d.c_in);
    }
  }
}

// ---- few channels: shapes side by side
// --------------------------------------------------------------------------------
// A recursion on C < 8 channels fills a fraction of each vector and pays a row's index and
// weight loads per shape; a group of G shapes side by side (row i of slot k at columns
// k G C .. (k+1) G C, shape g's channels at g C within it) runs the same recursion once on G C
// channels. Every lane is computed by the same operations in the same order as the per-shape
// recursion, so the results are the same bits whatever the grouping.
constexpr i64 kWideBelow = 8;  // channels
constexpr i64 kWideGroup = 8;  // shapes (8 x 3 channels x K 6 of 1500 vertices: ~1 MB)

// C floats, C < 8 mostly: fixed-size copies the compiler inlines (a call to memcpy per 3 floats
// cost as much as the recursion).
template <int N>
ARAPD_CHEB_INLINE void copy_fixed(float* dst, const float* src) {
  std::memcpy(dst, src, sizeof(float) * N);
}
ARAPD_CHEB_INLINE void copy_floats(float* dst, const float* src, i64 C) {
  switch (C) {
    case 1:
      return copy_fixed<1>(dst, src);
    case 2:
      return copy_fixed<2>(dst, src);
    case 3:
      return copy_fixed<3>(dst, src);
    case 4:
      return copy_fixed<4>(dst, src);
    case 5:
      return copy_fixed<5>(dst, src);
    case 6:
      return copy_fixed<6>(dst, src);
    case 7:
      return copy_fixed<7>(dst, src);
    default:
      std::memcpy(dst, src, sizeof(float) * C);
  }
}

// wide (stride ldw) slot k, shape g  <->  one shape's rows (stride ld) slot k, C channels each.
ARAPD_CHEB_INLINE void to_wide(i64 rows, int K, i64 C, i64 G, i64 g, const float* one, i64 ld,
                               float* wide, i64 ldw) {
  for (i64 i = 0; i < rows; ++i)
    for (int k = 0; k < K; ++k)
      copy_floats(wide + i * ldw + k * G * C + g * C, one + i * ld + k * C, C);
}
// Rows `rows` of shape g (all n, or the kept ones with r.keep) out of the wide layout.
ARAPD_CHEB_INLINE void from_wide(const ChebResampling& r, i64 rows, int K, i64 C, i64 G, i64 g,
                                 const float* wide, i64 ldw, float* one, i64 ld) {
  for (i64 j = 0; j < rows; ++j) {
    const i64 i = r.keep ? r.keep[j] : j;
    for (int k = 0; k < K; ++k)
      copy_floats(one + j * ld + k * C, wide + i * ldw + k * G * C + g * C, C);
  }
}

// Forward, input path with C_in < 8: X_k = T_k(L) x for shapes b0 .. b0 + G at once, then each
// shape's dense product as in forward_shape.
ARAPD_CHEB_INLINE void forward_wide_input(const ForwardWork& w, i64 b0, i64 G) {
  const ChebConvDims& d = w.d;
  const i64 C = d.c_in, ldw = padded_ld(d.K, G * C), ld = padded_ld(d.K, C);
  const i64 y_rows = output_rows(d, w.r);
  float* X = scratch(2, d.n * ldw);
  for (i64 g = 0; g < G; ++g) to_wide(d.n, 1, C, G, g, w.x + (b0 + g) * d.n * C, C, X, ldw);
  chebyshev_expand(w.L, d.K, G * C, X, ldw);
  float* E = scratch(0, y_rows * ld);
  for (i64 g = 0; g < G; ++g) {
    const i64 b = b0 + g;
    float* y_out = w.y + b * y_rows * d.c_out;
    float* y = w.elu && w.pre ? w.pre + b * y_rows * d.c_out : y_out;
    from_wide(w.r, y_rows, d.K, C, G, g, X, ldw, E, ld);
    gemm_nn(y_rows, d.K * C, d.c_out, E, ld, w.w, w.ldw, w.init, y, d.c_out);
    if (w.elu) elu(y, y_out, y_rows * d.c_out);
  }
}

// Forward, Clenshaw path (no r.up) with C_out < 8: each shape's U_k = x W_k, then Clenshaw for
// the G shapes at once.
ARAPD_CHEB_INLINE void forward_wide_clenshaw(const ForwardWork& w, i64 b0, i64 G) {
  const ChebConvDims& d = w.d;
  const i64 C = d.c_out, ldw = padded_ld(d.K, G * C), y_rows = output_rows(d, w.r);
  float* Uw = scratch(2, d.n * ldw);
  float* U = scratch(0, d.n * w.ldw);
  for (i64 g = 0; g < G; ++g) {
    gemm_nn(d.n, d.c_in, d.K * C, w.x + (b0 + g) * d.n * d.c_in, d.c_in, w.w, w.ldw, w.init, U,
            w.ldw);
    to_wide(d.n, d.K, C, G, g, U, w.ldw, Uw, ldw);
  }
  float* Y = scratch(1, d.n * G * C);
  clenshaw(w.L, d.K, G * C, Uw, ldw, Y, G * C);
  for (i64 g = 0; g < G; ++g) {
    const i64 b = b0 + g;
    float* y_out = w.y + b * y_rows * C;
    float* y = w.elu && w.pre ? w.pre + b * y_rows * C : y_out;
    from_wide(w.r, y_rows, 1, C, G, g, Y, G * C, y, C);
    if (w.elu) elu(y, y_out, y_rows * C);
  }
}

ARAPD_CHEB_INLINE void forward_range(const ForwardWork& w, i64 b0, i64 b1) {
  const ChebConvDims& d = w.d;
  const bool wide_input = w.input_path && !w.r.up && d.c_in < kWideBelow;
  const bool wide_clenshaw = !w.input_path && !w.r.up && d.c_out < kWideBelow;
  for (i64 b = b0; b < b1;) {
    const i64 G = std::min(kWideGroup, b1 - b);
    if (wide_input) {
      forward_wide_input(w, b, G);
    } else if (wide_clenshaw) {
      forward_wide_clenshaw(w, b, G);
    } else {
      for (i64 g = 0; g < G; ++g) forward_shape(w, b + g);
    }
    b += G;
  }
}

// Backward with the recursion on few channels, for shapes b0 .. b0 + G: the non-output path
// with C_in < 8 (X_k recomputed side by side), or the output path with C_out < 8 (G_k).
ARAPD_CHEB_INLINE void backward_wide(const BackwardWork& w, i64 b0, i64 G) {
  const ChebConvDims& d = w.d;
  const i64 y_rows = output_rows(d, w.r);
  if (!w.output_path) {
    const i64 C = d.c_in, ldw = padded_ld(d.K, G * C), ld = padded_ld(d.K, C), m = d.K * C;
    const i64 ldg = round8(d.c_out);
    float* X = scratch(2, d.n * ldw);
    for (i64 g = 0; g < G; ++g) to_wide(d.n, 1, C, G, g, w.x + (b0 + g) * d.n * C, C, X, ldw);
    chebyshev_expand(w.L, d.K, G * C, X, ldw);
    float* E = scratch(0, y_rows * ld);
    float* gr = scratch(1, y_rows * ldg);
    for (i64 g = 0; g < G; ++g) {
      const i64 b = b0 + g;
      output_gradient(w, b, gr, ldg, d.c_out);
      from_wide(w.r, y_rows, d.K, C, G, g, X, ldw, E, ld);
      gemm_tn(y_rows, m, d.c_out, E, ld, gr, ldg, w.dw_partial + b * w.dw_stride, ldg);
      if (!w.dx) continue;
      // dx = sum_k T_k(L) (g W_k^T) per shape, as backward_shape does.
      float* V = scratch(3, d.n * ld);
      input_terms(w, gr, ldg, m, ld, E, V);  // E is free again: its rows went into dW
      clenshaw(w.L, d.K, C, V, ld, w.dx + b * d.n * C, C);
    }
  } else {
    // G_k = T_k(L) g side by side (no r.keep: the selection takes the other path).
    const i64 C = d.c_out, ldw = padded_ld(d.K, G * C), p = d.K * C, ldg = padded_ld(d.K, C);
    float* Gw = scratch(2, d.n * ldw);
    float* one = scratch(0, d.n * ldg);
    for (i64 g = 0; g < G; ++g) {
      output_gradient(w, b0 + g, one, ldg, p);
      to_wide(d.n, 1, C, G, g, one, ldg, Gw, ldw);
    }
    chebyshev_expand(w.L, d.K, G * C, Gw, ldw);
    for (i64 g = 0; g < G; ++g) {
      const i64 b = b0 + g;
      from_wide(w.r, d.n, d.K, C, G, g, Gw, ldw, one, ldg);  // columns p .. ldg stay zero
      const float* x = w.x + b * d.n * d.c_in;
      gemm_tn(d.n, d.c_in, p, x, d.c_in, one, ldg, w.dw_partial + b * w.dw_stride, ldg);
      if (w.dx)
        gemm_nn(d.n, p, d.c_in, one, ldg, w.wt, w.ldwt, nullptr, w.dx + b * d.n * d.c_in, d.c_in);
    }
  }
}

ARAPD_CHEB_INLINE void backward_range(const BackwardWork& w, i64 b0, i64 b1) {
  const ChebConvDims& d = w.d;
  const bool wide = !w.r.up && (w.output_path ? d.c_out : d.c_in) < kWideBelow;
  for (i64 b = b0; b < b1;) {
    const i64 G = std::min(kWideGroup, b1 - b);
    if (wide) {
      backward_wide(w, b, G);
    } else {
      for (i64 g = 0; g < G; ++g) backward_shape(w, b + g);
    }
    b += G;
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

ARAPD_CHEB_INLINE void pool_range(const PoolWork& w, i64 b0, i64 b1) {
  for (i64 b = b0; b < b1; ++b) pool_shape(w, b);
}

// One entry point per instruction set, each running a contiguous range of shapes.
#define ARAPD_CHEB_TARGETS(Work, range_fn)                                                  \
  __attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma"))) void range_fn##_avx512( \
      const Work& w, i64 b0, i64 b1) {                                                      \
    range_fn(w, b0, b1);                                                                    \
  }                                                                                         \
  __attribute__((target("avx2,fma"))) void range_fn##_avx2(const Work& w, i64 b0, i64 b1) { \
    range_fn(w, b0, b1);                                                                    \
  }                                                                                         \
  void range_fn##_default(const Work& w, i64 b0, i64 b1) {                                  \
    range_fn(w, b0, b1);                                                                    \
  }

ARAPD_CHEB_TARGETS(ForwardWork, forward_range)
ARAPD_CHEB_TARGETS(BackwardWork, backward_range)
ARAPD_CHEB_TARGETS(PoolWork, pool_range)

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
                       const float* bias, bool elu, float* y, float* pre, SimdLevel simd,
                       const ChebResampling& r) {
  if (d.batch == 0 || d.n == 0 || d.c_out == 0 || output_rows(d, r) == 0) return;
  ForwardWork w{d, L, r, x, d.c_in <= d.c_out && !r.up, nullptr, 0, nullptr, bias, elu, y, pre};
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
  w.init = r.up ? nullptr : init.data();  // with r.up the bias is added after U
  run_batch<ForwardWork>(w, d.batch, conv_flops(d, L), simd, forward_range_avx512,
                         forward_range_avx2, forward_range_default);
}

void cheb_conv_backward(const ChebConvDims& d, const CsrView& L, const float* x,
                        const float* weight, const float* pre, bool elu, const float* dy, float* dx,
                        float* dweight, float* dbias, SimdLevel simd, const ChebResampling& r) {
  const i64 K = d.K, ci = d.c_in, co = d.c_out;
  std::fill(dweight, dweight + K * ci * co, 0.f);
  std::fill(dbias, dbias + co, 0.f);
  if (d.batch == 0 || d.n == 0 || output_rows(d, r) == 0) {
    if (dx) std::fill(dx, dx + d.batch * input_rows(d, r) * ci, 0.f);
    return;
  }
  // Sparse channels of each way: C_out once, or C_in for X_k (and again for dx's Clenshaw).
  // Resampling fixes the way: the dense products on the coarse (up) or kept rows.
  const bool output_path = r.up ? true : r.keep ? false : co <= ci * (dx ? 2 : 1);
  BackwardWork w{d, L,       r, x,      elu ? pre : nullptr, elu, dy, dx, output_path, nullptr,
                 0, nullptr, 0, nullptr};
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
  run_batch<BackwardWork>(w, d.batch, flops, simd, backward_range_avx512, backward_range_avx2,
                          backward_range_default);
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
  run_batch<PoolWork>(w, batch, flops, simd, pool_range_avx512, pool_range_avx2,
                      pool_range_default);
}

}  // namespace arapd::learn
