#include "geometry/kernels/svd3x3.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "geometry/core/error.h"

// The vector types below only cross force-inlined functions with internal linkage, so the
// psABI note about passing 32- or 64-byte vectors without AVX / AVX-512 does not concern us.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace arapd::geometry {
namespace {

// The kernel is written once over a "lane" type V: float (one matrix), or Twin<f16> / Twin<f8> /
// Twin<f4>, two GCC vectors of 16, 8 or 4 floats side by side (one matrix per lane). Every step
// is branch-free: conditions become lane masks and select(mask, a, b). The kernel is
// force-inlined into each dispatch target: Twin<f16> compiles to AVX-512 (32 zmm registers,
// mask-register selects) in the avx512 entry point, Twin<f8> to AVX2 in the avx2 one, Twin<f4>
// to SSE2 in the default one.
using f4 = float __attribute__((vector_size(16)));
using f8 = float __attribute__((vector_size(32)));
using f16 = float __attribute__((vector_size(64)));
// The lane-mask type of V (what `V < V` yields): int32 lanes of the same width.
template <class V>
using IntLanes = decltype(V{} < V{});

#define ARAPD_SVD_INLINE inline __attribute__((always_inline))

// Two vectors of one register each, every operation applied to both. The kernel is one long
// chain of dependent steps, so one register per step leaves the FP pipes idle on latency; two
// independent halves fill them. A GCC vector wider than the target's registers is no substitute:
// GCC lowers its selects to scalar code. 1M fits, one thread, AMD EPYC (Zen 4), issue 17:
// AVX-512 f16 33 -> Twin<f16> 41 M/s; AVX2 f8 14.5 -> Twin<f8> 22.4 (f16: 3.8); SSE2 f8 4.1 ->
// Twin<f4> 10.7.
template <class H>
struct Twin {
  H lo, hi;
};
template <class H>
struct TwinMask {
  IntLanes<H> lo, hi;
};
#define ARAPD_TWIN_OP(op)                                                    \
  template <class H>                                                         \
  ARAPD_SVD_INLINE Twin<H> operator op(const Twin<H>& a, const Twin<H>& b) { \
    return {a.lo op b.lo, a.hi op b.hi};                                     \
  }                                                                          \
  template <class H>                                                         \
  ARAPD_SVD_INLINE Twin<H> operator op(const Twin<H>& a, float b) {          \
    return {a.lo op b, a.hi op b};                                           \
  }                                                                          \
  template <class H>                                                         \
  ARAPD_SVD_INLINE Twin<H> operator op(float a, const Twin<H>& b) {          \
    return {a op b.lo, a op b.hi};                                           \
  }                                                                          \
  template <class H>                                                         \
  ARAPD_SVD_INLINE Twin<H>& operator op##=(Twin<H>& a, const Twin<H>& b) {   \
    a = a op b;                                                              \
    return a;                                                                \
  }
ARAPD_TWIN_OP(+)
ARAPD_TWIN_OP(-)
ARAPD_TWIN_OP(*)
ARAPD_TWIN_OP(/)
#undef ARAPD_TWIN_OP
template <class H>
ARAPD_SVD_INLINE Twin<H> operator-(const Twin<H>& a) {
  return {-a.lo, -a.hi};
}
template <class H>
ARAPD_SVD_INLINE TwinMask<H> operator<(const Twin<H>& a, const Twin<H>& b) {
  return {a.lo < b.lo, a.hi < b.hi};
}
template <class H>
ARAPD_SVD_INLINE TwinMask<H> operator>(const Twin<H>& a, const Twin<H>& b) {
  return {a.lo > b.lo, a.hi > b.hi};
}

// mask ? a : b, lane by lane (a bool for the scalar type).
template <class M, class V>
ARAPD_SVD_INLINE V select(const M& mask, const V& a, const V& b) {
  return mask ? a : b;
}
template <class H>
ARAPD_SVD_INLINE Twin<H> select(const TwinMask<H>& mask, const Twin<H>& a, const Twin<H>& b) {
  return {mask.lo ? a.lo : b.lo, mask.hi ? a.hi : b.hi};
}

constexpr float kGamma = 5.828427124746190f;  // (1 + sqrt 2)^2 = cot^2(pi/8)
constexpr float kCStar = 0.923879532511287f;  // cos(pi/8)
constexpr float kSStar = 0.382683432365090f;  // sin(pi/8)
// Below this a squared quantity is treated as zero. The kernel works on A / max|a_ij|, so
// entries of A^T A are O(1) and 1e-30 is ~1e-23 of machine precision at that scale.
constexpr float kTiny = 1e-30f;
// Jacobi sweeps. McAdams et al. use 4; with these approximate rotations 4 sweeps leave ~1 in 1000
// random Gaussian matrices with a reconstruction error above 1e-3, while 5 reach the float32
// plateau of this method (max ~1.2e-5 relative over 20k matrices, median 2.3e-6).
constexpr int kSweeps = 4;

template <class V>
ARAPD_SVD_INLINE V splat(float x) {
  return V{} + x;
}

ARAPD_SVD_INLINE float vabs(float x) {
  return std::fabs(x);
}
template <class V>
ARAPD_SVD_INLINE V vabs(const V& x) {
  return (V)((IntLanes<V>)x & 0x7fffffff);
}
template <class H>
ARAPD_SVD_INLINE Twin<H> vabs(const Twin<H>& x) {
  return {vabs(x.lo), vabs(x.hi)};
}

template <class V>
ARAPD_SVD_INLINE V vmax(const V& a, const V& b) {
  return select(a > b, a, b);
}

// Reciprocal square root without a sqrt instruction (so it vectorizes under any target): bit-level
// initial guess (relative error <= 1.8e-3) refined by Newton steps, each squaring the error.
ARAPD_SVD_INLINE float rsqrt_seed(float x) {
  std::int32_t i;
  std::memcpy(&i, &x, sizeof i);
  i = 0x5f375a86 - (i >> 1);
  float y;
  std::memcpy(&y, &i, sizeof y);
  return y;
}
template <class V>
ARAPD_SVD_INLINE V rsqrt_seed(const V& x) {
  return (V)(0x5f375a86 - ((IntLanes<V>)x >> 1));
}
template <class H>
ARAPD_SVD_INLINE Twin<H> rsqrt_seed(const Twin<H>& x) {
  return {rsqrt_seed(x.lo), rsqrt_seed(x.hi)};
}

template <class V>
ARAPD_SVD_INLINE V newton_rsqrt(const V& x, const V& y) {
  return y * (1.5f - 0.5f * x * y * y);
}
// ~5e-6 relative: enough where only a ratio matters (Givens rotations are scale invariant).
template <class V>
ARAPD_SVD_INLINE V rsqrt_fast(const V& x) {
  return newton_rsqrt(x, newton_rsqrt(x, rsqrt_seed(x)));
}
// Float-rounding accurate (~1e-7 relative).
template <class V>
ARAPD_SVD_INLINE V rsqrt_accurate(const V& x) {
  return newton_rsqrt(x, rsqrt_fast(x));
}

// q <- q * (ch, sh e_k), the quaternion of a rotation about axis e_k, for a cyclic (p, q, k).
template <class V>
ARAPD_SVD_INLINE void quat_mul_axis(V& qp, V& qq, V& qk, V& qw, const V& ch, const V& sh) {
  const V np = ch * qp + sh * qq;
  const V nq = ch * qq - sh * qp;
  const V nk = ch * qk + sh * qw;
  const V nw = ch * qw - sh * qk;
  qp = np;
  qq = nq;
  qk = nk;
  qw = nw;
}

// One approximate Jacobi conjugation S <- G^T S G in the cyclic plane (p, q) (k the third axis),
// G the rotation by theta about e_k. theta/2 is approximated from the 2x2 block
// [[spp, spq], [spq, sqq]] by tan(theta/2) ~ spq / (2 (spp - sqq)) (exact to first order), capped
// at pi/8 where the approximation is poor (McAdams et al. section 2.2). S carries a common scale
// factor from the inexact normalization, which leaves its eigenvectors unchanged.
template <class V>
ARAPD_SVD_INLINE void jacobi_conjugate(V& spp, V& sqq, V& spq, V& sqk, V& skp, V& qp, V& qq, V& qk,
                                       V& qw) {
  V ch = 2.f * (spp - sqq);
  V sh = spq;
  const auto approx_ok = kGamma * sh * sh < ch * ch;
  const V w = rsqrt_fast(ch * ch + sh * sh);
  ch = select(approx_ok, w * ch, splat<V>(kCStar));
  sh = select(approx_ok, w * sh, splat<V>(kSStar));
  const auto done = spq * spq < splat<V>(kTiny);  // already diagonal in this plane
  ch = select(done, splat<V>(1.f), ch);
  sh = select(done, splat<V>(0.f), sh);
  const V c = ch * ch - sh * sh;
  const V s = 2.f * ch * sh;
  const V cc = c * c, ss = s * s, cs = c * s;
  const V npp = cc * spp + 2.f * cs * spq + ss * sqq;
  const V nqq = ss * spp - 2.f * cs * spq + cc * sqq;
  const V npq = (cc - ss) * spq - cs * (spp - sqq);
  const V nkp = c * skp + s * sqk;
  const V nqk = c * sqk - s * skp;
  spp = npp;
  sqq = nqq;
  spq = npq;
  skp = nkp;
  sqk = nqk;
  quat_mul_axis(qp, qq, qk, qw, ch, sh);
}

// Rotation matrix (row-major) of the quaternion q = (w, x, y, z), any nonzero norm. The
// homogeneous form scaled by 1 / |q|^2 keeps the result orthogonal to float rounding (the
// 1 - 2 (y^2 + z^2) form turns a norm error into a non-orthogonal error).
template <class V>
ARAPD_SVD_INLINE void quat_to_matrix(const V& w, const V& x, const V& y, const V& z, V (&m)[9]) {
  const V ww = w * w, xx = x * x, yy = y * y, zz = z * z;
  const V n2 = 1.f / (ww + xx + yy + zz);
  const V two_n2 = 2.f * n2;
  const V xy = x * y, xz = x * z, yz = y * z;
  const V wx = w * x, wy = w * y, wz = w * z;
  m[0] = (ww + xx - yy - zz) * n2;
  m[1] = (xy - wz) * two_n2;
  m[2] = (xz + wy) * two_n2;
  m[3] = (xy + wz) * two_n2;
  m[4] = (ww - xx + yy - zz) * n2;
  m[5] = (yz - wx) * two_n2;
  m[6] = (xz - wy) * two_n2;
  m[7] = (yz + wx) * two_n2;
  m[8] = (ww - xx - yy + zz) * n2;
}

// Swaps columns i and j of B and V where mask holds, negating the new column j so that det V
// stays +1 (B = A V keeps holding).
template <class V, class Mask>
ARAPD_SVD_INLINE void cond_swap_columns(const Mask& mask, int i, int j, V (&b)[9], V (&v)[9],
                                        V& rho_i, V& rho_j) {
  for (int r = 0; r < 3; ++r) {
    const V bi = b[3 * r + i], bj = b[3 * r + j];
    b[3 * r + i] = select(mask, bj, bi);
    b[3 * r + j] = select(mask, -bi, bj);
    const V vi = v[3 * r + i], vj = v[3 * r + j];
    v[3 * r + i] = select(mask, vj, vi);
    v[3 * r + j] = select(mask, -vi, vj);
  }
  const V ri = rho_i, rj = rho_j;
  rho_i = select(mask, rj, ri);
  rho_j = select(mask, ri, rj);
}

// Half-angle (ch, sh) of the Givens rotation that maps (a1, a2) to (|(a1, a2)|, 0)
// (McAdams et al. section 2.4): tan(phi/2) = a2 / (a1 + r), computed without cancellation.
template <class V>
ARAPD_SVD_INLINE void qr_givens(const V& a1, const V& a2, V& ch, V& sh) {
  const V r2 = a1 * a1 + a2 * a2;
  const V rho = r2 * rsqrt_accurate(vmax(r2, splat<V>(kTiny)));
  const V h = select(r2 > splat<V>(kTiny), a2, splat<V>(0.f));
  const V g = vabs(a1) + vmax(rho, splat<V>(1e-15f));
  const auto neg = a1 < splat<V>(0.f);
  ch = select(neg, h, g);
  sh = select(neg, g, h);
  // Accurate normalization: rows touched by earlier rotations must not carry a different scale
  // from untouched rows, or the next rotation angle is off by that scale error.
  const V w = rsqrt_accurate(ch * ch + sh * sh);
  ch *= w;
  sh *= w;
}

// Applies the Givens rotation (ch, sh) to rows p and q of B, columns from first_col on.
template <class V>
ARAPD_SVD_INLINE void givens_rows(const V& ch, const V& sh, int p, int q, int first_col,
                                  V (&b)[9]) {
  const V c = ch * ch - sh * sh;
  const V s = 2.f * ch * sh;
  for (int j = first_col; j < 3; ++j) {
    const V bp = b[3 * p + j], bq = b[3 * q + j];
    b[3 * p + j] = c * bp + s * bq;
    b[3 * q + j] = c * bq - s * bp;
  }
}

// One exact one-sided (Hestenes) Jacobi rotation of columns i and j of B = A V, applied to V too.
// The eigenvectors of A^T A from step 1 are accurate only to ~eps sigma_0^2 / gap; working on the
// columns of B itself resolves the small singular values to ~eps sigma_0 instead.
template <class V>
ARAPD_SVD_INLINE void hestenes_rotate(int i, int j, V (&b)[9], V (&v)[9]) {
  const V alpha = b[i] * b[i] + b[3 + i] * b[3 + i] + b[6 + i] * b[6 + i];
  const V beta = b[j] * b[j] + b[3 + j] * b[3 + j] + b[6 + j] * b[6 + j];
  const V gamma = b[i] * b[j] + b[3 + i] * b[3 + j] + b[6 + i] * b[6 + j];
  // tan(theta) = t, the smaller root of t^2 + 2 zeta t - 1 = 0, zeta = (alpha - beta) / (2 gamma),
  // written without dividing by gamma.
  const V d = alpha - beta;
  const V h2 = d * d + 4.f * gamma * gamma;
  const V h = h2 * rsqrt_accurate(vmax(h2, splat<V>(kTiny)));
  const V num = select(d < splat<V>(0.f), -2.f * gamma, 2.f * gamma);
  const V den = vabs(d) + h;
  const V t = select(den > splat<V>(kTiny), num / vmax(den, splat<V>(kTiny)), splat<V>(0.f));
  const V c = rsqrt_accurate(1.f + t * t);
  const V s = c * t;
  for (int r = 0; r < 3; ++r) {
    const V bi = b[3 * r + i], bj = b[3 * r + j];
    b[3 * r + i] = c * bi + s * bj;
    b[3 * r + j] = c * bj - s * bi;
    const V vi = v[3 * r + i], vj = v[3 * r + j];
    v[3 * r + i] = c * vi + s * vj;
    v[3 * r + j] = c * vj - s * vi;
  }
}

template <class V>
ARAPD_SVD_INLINE void svd_kernel(const V (&a_in)[9], V (&u)[9], V (&sigma)[3], V (&v)[9]) {
  // Scale by the largest entry: keeps A^T A (4th powers of the input scale) inside float range.
  V amax = vabs(a_in[0]);
  for (int k = 1; k < 9; ++k) amax = vmax(amax, vabs(a_in[k]));
  const V scale = select(amax > splat<V>(1e-35f), amax, splat<V>(1.f));
  const V inv_scale = 1.f / scale;
  V a[9];
  for (int k = 0; k < 9; ++k) a[k] = a_in[k] * inv_scale;

  // 1. S = A^T A, then Jacobi sweeps over the cyclic planes (0,1), (1,2), (2,0).
  V s00 = a[0] * a[0] + a[3] * a[3] + a[6] * a[6];
  V s01 = a[0] * a[1] + a[3] * a[4] + a[6] * a[7];
  V s02 = a[0] * a[2] + a[3] * a[5] + a[6] * a[8];
  V s11 = a[1] * a[1] + a[4] * a[4] + a[7] * a[7];
  V s12 = a[1] * a[2] + a[4] * a[5] + a[7] * a[8];
  V s22 = a[2] * a[2] + a[5] * a[5] + a[8] * a[8];
  V qw = splat<V>(1.f), qx = splat<V>(0.f), qy = splat<V>(0.f), qz = splat<V>(0.f);
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    jacobi_conjugate(s00, s11, s01, s12, s02, qx, qy, qz, qw);
    jacobi_conjugate(s11, s22, s12, s02, s01, qy, qz, qx, qw);
    jacobi_conjugate(s22, s00, s02, s01, s12, qz, qx, qy, qw);
  }
  quat_to_matrix(qw, qx, qy, qz, v);

  // 2. B = A V, one polishing sweep of one-sided Jacobi on its columns; sort them by decreasing
  // squared norm (a 3-element sorting network).
  V b[9];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      b[3 * r + c] = a[3 * r] * v[c] + a[3 * r + 1] * v[3 + c] + a[3 * r + 2] * v[6 + c];
    }
  }
  hestenes_rotate(0, 1, b, v);
  hestenes_rotate(1, 2, b, v);
  hestenes_rotate(0, 2, b, v);
  V rho0 = b[0] * b[0] + b[3] * b[3] + b[6] * b[6];
  V rho1 = b[1] * b[1] + b[4] * b[4] + b[7] * b[7];
  V rho2 = b[2] * b[2] + b[5] * b[5] + b[8] * b[8];
  cond_swap_columns(rho0 < rho1, 0, 1, b, v, rho0, rho1);
  cond_swap_columns(rho0 < rho2, 0, 2, b, v, rho0, rho2);
  cond_swap_columns(rho1 < rho2, 1, 2, b, v, rho1, rho2);

  // 3. QR of B by Givens on rows (0,1), (0,2), (1,2); U = G1 G2 G3 as a quaternion. The plane
  // (0,2) is anti-cyclic: its rotation axis is -e_y.
  V r[9];
  for (int k = 0; k < 9; ++k) r[k] = b[k];
  V ch, sh;
  qr_givens(r[0], r[3], ch, sh);
  givens_rows(ch, sh, 0, 1, 0, r);
  V uw = ch, ux = splat<V>(0.f), uy = splat<V>(0.f), uz = sh;
  qr_givens(r[0], r[6], ch, sh);
  givens_rows(ch, sh, 0, 2, 0, r);
  quat_mul_axis(uz, ux, uy, uw, ch, -sh);
  qr_givens(r[4], r[7], ch, sh);
  givens_rows(ch, sh, 1, 2, 1, r);
  quat_mul_axis(uy, uz, ux, uw, ch, sh);
  quat_to_matrix(uw, ux, uy, uz, u);

  // sigma = diag(U^T B), from the exactly normalized U rather than the Givens-scaled R.
  for (int c = 0; c < 3; ++c) {
    sigma[c] = scale * (u[c] * b[c] + u[3 + c] * b[3 + c] + u[6 + c] * b[6 + c]);
  }
}

template <class V>
ARAPD_SVD_INLINE void svd_batch(std::int64_t count, const float* const a[9], float* const u[9],
                                float* const sigma[3], float* const v[9]) {
  constexpr int kW = sizeof(V) / sizeof(float);
  // The tail group goes through zero-padded copies (0 is a valid input), so that every load and
  // store has a compile-time size and the kernel is inlined once.
  float ta[9][kW] = {}, tu[9][kW], ts[3][kW], tv[9][kW];
  for (std::int64_t m0 = 0; m0 < count; m0 += kW) {
    const bool tail = count - m0 < kW;
    const std::size_t bytes = sizeof(float) * static_cast<std::size_t>(count - m0);
    const float* pa[9];
    float *pu[9], *ps[3], *pv[9];
    for (int k = 0; k < 9; ++k) {
      if (tail) std::memcpy(ta[k], a[k] + m0, bytes);
      pa[k] = tail ? ta[k] : a[k] + m0;
      pu[k] = tail || !u ? tu[k] : u[k] + m0;
      pv[k] = tail || !v ? tv[k] : v[k] + m0;
    }
    for (int k = 0; k < 3; ++k) ps[k] = tail || !sigma ? ts[k] : sigma[k] + m0;
    V A[9], U[9], S[3], W[9];
    for (int k = 0; k < 9; ++k) std::memcpy(&A[k], pa[k], sizeof(V));
    svd_kernel(A, U, S, W);
    for (int k = 0; k < 9; ++k) {
      if (u) std::memcpy(pu[k], &U[k], sizeof(V));
      if (v) std::memcpy(pv[k], &W[k], sizeof(V));
    }
    for (int k = 0; k < 3; ++k) {
      if (sigma) std::memcpy(ps[k], &S[k], sizeof(V));
    }
    if (!tail) continue;
    for (int k = 0; k < 9; ++k) {
      if (u) std::memcpy(u[k] + m0, tu[k], bytes);
      if (v) std::memcpy(v[k] + m0, tv[k], bytes);
    }
    for (int k = 0; k < 3; ++k) {
      if (sigma) std::memcpy(sigma[k] + m0, ts[k], bytes);
    }
  }
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma"))) void svd_batch_avx512(
    std::int64_t count, const float* const a[9], float* const u[9], float* const sigma[3],
    float* const v[9]) {
  svd_batch<Twin<f16>>(count, a, u, sigma, v);
}

__attribute__((target("avx2,fma"))) void svd_batch_avx2(std::int64_t count, const float* const a[9],
                                                        float* const u[9], float* const sigma[3],
                                                        float* const v[9]) {
  svd_batch<Twin<f8>>(count, a, u, sigma, v);
}

void svd_batch_default(std::int64_t count, const float* const a[9], float* const u[9],
                       float* const sigma[3], float* const v[9]) {
  svd_batch<Twin<f4>>(count, a, u, sigma, v);
}

}  // namespace

Svd3x3 svd3x3(const Eigen::Matrix3f& A) {
  float a[9], u[9], s[3], v[9];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) a[3 * r + c] = A(r, c);
  }
  svd_kernel(a, u, s, v);
  Svd3x3 out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      out.U(r, c) = u[3 * r + c];
      out.V(r, c) = v[3 * r + c];
    }
    out.sigma(r) = s[r];
  }
  return out;
}

void svd3x3(std::int64_t count, const float* const a[9], float* const u[9], float* const sigma[3],
            float* const v[9], SimdLevel level) {
  if (level > hardware_simd_level()) {
    throw InputError(std::string("svd3x3: SIMD level ") + simd_level_name(level) +
                     " requested, this CPU supports up to " +
                     simd_level_name(hardware_simd_level()));
  }
  if (count <= 0) return;
  switch (level) {
    case SimdLevel::kAvx512:
      svd_batch_avx512(count, a, u, sigma, v);
      break;
    case SimdLevel::kAvx2:
      svd_batch_avx2(count, a, u, sigma, v);
      break;
    case SimdLevel::kDefault:
      svd_batch_default(count, a, u, sigma, v);
      break;
  }
}

void svd3x3(std::int64_t count, const float* const a[9], float* const u[9], float* const sigma[3],
            float* const v[9]) {
  svd3x3(count, a, u, sigma, v, best_simd_level());
}

}  // namespace arapd::geometry
