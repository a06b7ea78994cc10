// Per-vertex map fits and residuals r_i on CUDA (paper section "Stage III", eq.
// Eq:Deformation:i; the CPU reference and the exact definitions are in
// geometry/kernels/fit_rotations.h). A line-by-line port of shaders/fit_rotations.comp, which ports
// geometry/kernels/svd3x3.cpp: one thread per (pair, vertex) item g (pair g / n, vertex g % n).
//
// Per item: M = sum_j dp dq^T over the CSR 1-ring (dp = p_i - p_j, dq = q_i - q_j, float32),
// plus C = sum_j dp dp^T and pp = trace C for similarity/affine; the 3x3 SVD in registers
// (McAdams et al. 2011: scale by max |a_ij|, 4 approximate Jacobi sweeps on A^T A with the
// quaternion accumulated, one exact one-sided Jacobi sweep on B = A V, sorting with
// sign-consistent swaps, QR by 3 Givens rotations, sigma = diag(U^T B)); then
//   rigid       R = V U^T (U, V proper, sigma_2 signed)
//   similarity  s R, s = max(sigma_0 + sigma_1 + sigma_2, 0) / pp (0 when pp = 0)
//   affine      A = M^T C^+, C^+ = V_C diag(1/sigma or 0) U_C^T, cut at rcond |sigma_0|
// and r_i = sqrt(sum_j |A dp - dq|^2) evaluated directly over a second pass of the ring.
// All loops over the 3x3 entries are unrolled so the matrices stay in registers.

#include <cstdint>
#include <stdexcept>
#include <string>

#include "gpu/cuda/kernels.h"

namespace arapd::gpu::cuda {
namespace {

constexpr float kGamma = 5.828427124746190f;  // (1 + sqrt 2)^2
constexpr float kCStar = 0.923879532511287f;  // cos(pi/8)
constexpr float kSStar = 0.382683432365090f;  // sin(pi/8)
constexpr float kTiny = 1e-30f;
constexpr int kSweeps = 4;
constexpr int kFitBlock = 128;

// rsqrt by the bit-level seed and Newton steps, as on the CPU (not the hardware rsqrtf, so the
// rounding follows the CPU and shader paths).
__device__ __forceinline__ float rsqrt_seed(float x) {
  return __int_as_float(0x5f375a86 - (__float_as_int(x) >> 1));
}
__device__ __forceinline__ float newton_rsqrt(float x, float y) {
  return y * (1.5f - 0.5f * x * y * y);
}
__device__ __forceinline__ float rsqrt_fast(float x) {
  return newton_rsqrt(x, newton_rsqrt(x, rsqrt_seed(x)));
}
__device__ __forceinline__ float rsqrt_accurate(float x) {
  return newton_rsqrt(x, rsqrt_fast(x));
}

// q <- q * (ch, sh e_k) for a cyclic (p, q, k).
__device__ __forceinline__ void quat_mul_axis(float& qp, float& qq, float& qk, float& qw, float ch,
                                              float sh) {
  const float np = ch * qp + sh * qq;
  const float nq = ch * qq - sh * qp;
  const float nk = ch * qk + sh * qw;
  const float nw = ch * qw - sh * qk;
  qp = np;
  qq = nq;
  qk = nk;
  qw = nw;
}

// One approximate Jacobi conjugation S <- G^T S G in the cyclic plane (p, q).
__device__ __forceinline__ void jacobi_conjugate(float& spp, float& sqq, float& spq, float& sqk,
                                                 float& skp, float& qp, float& qq, float& qk,
                                                 float& qw) {
  float ch = 2.0f * (spp - sqq);
  float sh = spq;
  const bool approx_ok = kGamma * sh * sh < ch * ch;
  const float w = rsqrt_fast(ch * ch + sh * sh);
  ch = approx_ok ? w * ch : kCStar;
  sh = approx_ok ? w * sh : kSStar;
  const bool done = spq * spq < kTiny;
  ch = done ? 1.0f : ch;
  sh = done ? 0.0f : sh;
  const float c = ch * ch - sh * sh;
  const float s = 2.0f * ch * sh;
  const float cc = c * c, ss = s * s, cs = c * s;
  const float npp = cc * spp + 2.0f * cs * spq + ss * sqq;
  const float nqq = ss * spp - 2.0f * cs * spq + cc * sqq;
  const float npq = (cc - ss) * spq - cs * (spp - sqq);
  const float nkp = c * skp + s * sqk;
  const float nqk = c * sqk - s * skp;
  spp = npp;
  sqq = nqq;
  spq = npq;
  skp = nkp;
  sqk = nqk;
  quat_mul_axis(qp, qq, qk, qw, ch, sh);
}

// Row-major rotation matrix of the quaternion (w, x, y, z), any nonzero norm.
__device__ __forceinline__ void quat_to_matrix(float w, float x, float y, float z, float m[9]) {
  const float ww = w * w, xx = x * x, yy = y * y, zz = z * z;
  const float n2 = 1.0f / (ww + xx + yy + zz);
  const float two_n2 = 2.0f * n2;
  const float xy = x * y, xz = x * z, yz = y * z;
  const float wx = w * x, wy = w * y, wz = w * z;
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

// Swaps columns i and j of B and V where mask holds, negating the new column j (det V = +1).
__device__ __forceinline__ void cond_swap_columns(bool mask, int i, int j, float b[9], float v[9],
                                                  float& rho_i, float& rho_j) {
#pragma unroll
  for (int r = 0; r < 3; ++r) {
    const float bi = b[3 * r + i], bj = b[3 * r + j];
    b[3 * r + i] = mask ? bj : bi;
    b[3 * r + j] = mask ? -bi : bj;
    const float vi = v[3 * r + i], vj = v[3 * r + j];
    v[3 * r + i] = mask ? vj : vi;
    v[3 * r + j] = mask ? -vi : vj;
  }
  const float ri = rho_i, rj = rho_j;
  rho_i = mask ? rj : ri;
  rho_j = mask ? ri : rj;
}

// Half-angle (ch, sh) of the Givens rotation taking (a1, a2) to (|(a1, a2)|, 0).
__device__ __forceinline__ void qr_givens(float a1, float a2, float& ch, float& sh) {
  const float r2 = a1 * a1 + a2 * a2;
  const float rho = r2 * rsqrt_accurate(fmaxf(r2, kTiny));
  const float h = r2 > kTiny ? a2 : 0.0f;
  const float g = fabsf(a1) + fmaxf(rho, 1e-15f);
  const bool neg = a1 < 0.0f;
  ch = neg ? h : g;
  sh = neg ? g : h;
  const float w = rsqrt_accurate(ch * ch + sh * sh);
  ch *= w;
  sh *= w;
}

// Givens rotation (ch, sh) on rows p and q of B, columns from first_col on.
__device__ __forceinline__ void givens_rows(float ch, float sh, int p, int q, int first_col,
                                            float b[9]) {
  const float c = ch * ch - sh * sh;
  const float s = 2.0f * ch * sh;
#pragma unroll
  for (int j = 0; j < 3; ++j) {
    if (j < first_col) continue;
    const float bp = b[3 * p + j], bq = b[3 * q + j];
    b[3 * p + j] = c * bp + s * bq;
    b[3 * q + j] = c * bq - s * bp;
  }
}

// One exact one-sided Jacobi rotation of columns i and j of B = A V, applied to V too.
__device__ __forceinline__ void hestenes_rotate(int i, int j, float b[9], float v[9]) {
  const float alpha = b[i] * b[i] + b[3 + i] * b[3 + i] + b[6 + i] * b[6 + i];
  const float beta = b[j] * b[j] + b[3 + j] * b[3 + j] + b[6 + j] * b[6 + j];
  const float gamma = b[i] * b[j] + b[3 + i] * b[3 + j] + b[6 + i] * b[6 + j];
  const float d = alpha - beta;
  const float h2 = d * d + 4.0f * gamma * gamma;
  const float h = h2 * rsqrt_accurate(fmaxf(h2, kTiny));
  const float num = d < 0.0f ? -2.0f * gamma : 2.0f * gamma;
  const float den = fabsf(d) + h;
  const float t = den > kTiny ? num / fmaxf(den, kTiny) : 0.0f;
  const float c = rsqrt_accurate(1.0f + t * t);
  const float s = c * t;
#pragma unroll
  for (int r = 0; r < 3; ++r) {
    const float bi = b[3 * r + i], bj = b[3 * r + j];
    b[3 * r + i] = c * bi + s * bj;
    b[3 * r + j] = c * bj - s * bi;
    const float vi = v[3 * r + i], vj = v[3 * r + j];
    v[3 * r + i] = c * vi + s * vj;
    v[3 * r + j] = c * vj - s * vi;
  }
}

// A = U diag(sigma) V^T, U and V proper rotations, sigma_2 signed (row-major 3x3 arrays).
__device__ __forceinline__ void svd3x3(const float a_in[9], float u[9], float sigma[3],
                                       float v[9]) {
  float amax = fabsf(a_in[0]);
#pragma unroll
  for (int k = 1; k < 9; ++k) amax = fmaxf(amax, fabsf(a_in[k]));
  const float scale = amax > 1e-35f ? amax : 1.0f;
  const float inv_scale = 1.0f / scale;
  float a[9];
#pragma unroll
  for (int k = 0; k < 9; ++k) a[k] = a_in[k] * inv_scale;

  float s00 = a[0] * a[0] + a[3] * a[3] + a[6] * a[6];
  float s01 = a[0] * a[1] + a[3] * a[4] + a[6] * a[7];
  float s02 = a[0] * a[2] + a[3] * a[5] + a[6] * a[8];
  float s11 = a[1] * a[1] + a[4] * a[4] + a[7] * a[7];
  float s12 = a[1] * a[2] + a[4] * a[5] + a[7] * a[8];
  float s22 = a[2] * a[2] + a[5] * a[5] + a[8] * a[8];
  float qw = 1.0f, qx = 0.0f, qy = 0.0f, qz = 0.0f;
#pragma unroll
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    jacobi_conjugate(s00, s11, s01, s12, s02, qx, qy, qz, qw);
    jacobi_conjugate(s11, s22, s12, s02, s01, qy, qz, qx, qw);
    jacobi_conjugate(s22, s00, s02, s01, s12, qz, qx, qy, qw);
  }
  quat_to_matrix(qw, qx, qy, qz, v);

  float b[9];
#pragma unroll
  for (int r = 0; r < 3; ++r) {
#pragma unroll
    for (int c = 0; c < 3; ++c) {
      b[3 * r + c] = a[3 * r] * v[c] + a[3 * r + 1] * v[3 + c] + a[3 * r + 2] * v[6 + c];
    }
  }
  hestenes_rotate(0, 1, b, v);
  hestenes_rotate(1, 2, b, v);
  hestenes_rotate(0, 2, b, v);
  float rho0 = b[0] * b[0] + b[3] * b[3] + b[6] * b[6];
  float rho1 = b[1] * b[1] + b[4] * b[4] + b[7] * b[7];
  float rho2 = b[2] * b[2] + b[5] * b[5] + b[8] * b[8];
  cond_swap_columns(rho0 < rho1, 0, 1, b, v, rho0, rho1);
  cond_swap_columns(rho0 < rho2, 0, 2, b, v, rho0, rho2);
  cond_swap_columns(rho1 < rho2, 1, 2, b, v, rho1, rho2);

  float r[9];
#pragma unroll
  for (int k = 0; k < 9; ++k) r[k] = b[k];
  float ch, sh;
  qr_givens(r[0], r[3], ch, sh);
  givens_rows(ch, sh, 0, 1, 0, r);
  float uw = ch, ux = 0.0f, uy = 0.0f, uz = sh;
  qr_givens(r[0], r[6], ch, sh);
  givens_rows(ch, sh, 0, 2, 0, r);
  quat_mul_axis(uz, ux, uy, uw, ch, -sh);  // plane (0, 2) is anti-cyclic: axis -e_y
  qr_givens(r[4], r[7], ch, sh);
  givens_rows(ch, sh, 1, 2, 1, r);
  quat_mul_axis(uy, uz, ux, uw, ch, sh);
  quat_to_matrix(uw, ux, uy, uz, u);

#pragma unroll
  for (int c = 0; c < 3; ++c) {
    sigma[c] = scale * (u[c] * b[c] + u[3 + c] * b[3 + c] + u[6 + c] * b[6 + c]);
  }
}

// R = V U^T (row-major), the rotation maximising trace(R A) for A = U diag(sigma) V^T.
__device__ __forceinline__ void v_ut(const float u[9], const float v[9], float R[9]) {
#pragma unroll
  for (int r = 0; r < 3; ++r) {
#pragma unroll
    for (int c = 0; c < 3; ++c) {
      R[3 * r + c] =
          v[3 * r] * u[3 * c] + v[3 * r + 1] * u[3 * c + 1] + v[3 * r + 2] * u[3 * c + 2];
    }
  }
}

__device__ __forceinline__ void load3(const float* __restrict__ base, std::int64_t point,
                                      float out[3]) {
  const float* p = base + 3 * point;
  out[0] = __ldg(p);
  out[1] = __ldg(p + 1);
  out[2] = __ldg(p + 2);
}

// The edge (i, j) of the ring in both shapes: dp = p_i - p_j, dq = q_i - q_j (what the M sums and
// the residual pass both read).
__device__ __forceinline__ void edge_vectors(const float* __restrict__ P,
                                             const float* __restrict__ Q, std::int64_t j,
                                             const float pi[3], const float qi[3], float dp[3],
                                             float dq[3]) {
  float pj[3], qj[3];
  load3(P, j, pj);
  load3(Q, j, qj);
#pragma unroll
  for (int a = 0; a < 3; ++a) {
    dp[a] = pi[a] - pj[a];
    dq[a] = qi[a] - qj[a];
  }
}

__global__ void __launch_bounds__(kFitBlock) fit_rotations_kernel(FitRotationsArgs args) {
  const std::int64_t item = static_cast<std::int64_t>(blockIdx.x) * kFitBlock + threadIdx.x;
  const std::int64_t n = args.n;
  if (item >= args.num_p * n) return;
  const std::int64_t pb = item / n;
  const std::int32_t i = static_cast<std::int32_t>(item - pb * n);
  const std::int64_t qb = __ldg(args.pairs + pb);
  if (qb < 0 || qb >= args.num_q) {  // device-side pairs are not checked on the host
    if (args.maps != nullptr) {
#pragma unroll
      for (int k = 0; k < 9; ++k) args.maps[9 * item + k] = __int_as_float(0x7fc00000);
    }
    if (args.residuals != nullptr) args.residuals[item] = __int_as_float(0x7fc00000);
    return;
  }
  const float* __restrict__ P = args.P + 3 * pb * n;  // shape pb of P
  const float* __restrict__ Q = args.Q + 3 * qb * n;  // shape pairs[pb] of the Q set
  float pi[3], qi[3];
  load3(P, i, pi);
  load3(Q, i, qi);
  const std::int32_t j0 = __ldg(args.offsets + i), j1 = __ldg(args.offsets + i + 1);

  float m[9];
#pragma unroll
  for (int k = 0; k < 9; ++k) m[k] = 0.0f;
  float c00 = 0.0f, c01 = 0.0f, c02 = 0.0f, c11 = 0.0f, c12 = 0.0f, c22 = 0.0f;
  for (std::int32_t e = j0; e < j1; ++e) {
    float dp[3], dq[3];
    edge_vectors(P, Q, __ldg(args.neighbors + e), pi, qi, dp, dq);
#pragma unroll
    for (int r = 0; r < 3; ++r) {
      m[3 * r] += dp[r] * dq[0];
      m[3 * r + 1] += dp[r] * dq[1];
      m[3 * r + 2] += dp[r] * dq[2];
    }
    c00 += dp[0] * dp[0];
    c01 += dp[0] * dp[1];
    c02 += dp[0] * dp[2];
    c11 += dp[1] * dp[1];
    c12 += dp[1] * dp[2];
    c22 += dp[2] * dp[2];
  }

  float A[9], u[9], s[3], v[9];
  if (args.mode != 2) {
    svd3x3(m, u, s, v);
    v_ut(u, v, A);
    if (args.mode == 1) {
      const float pp = c00 + c11 + c22;
      const float tr = s[0] + s[1] + s[2];
      const float scale = pp > 0.0f ? fmaxf(tr, 0.0f) / pp : 0.0f;
#pragma unroll
      for (int k = 0; k < 9; ++k) A[k] *= scale;
    }
  } else {
    const float cm[9] = {c00, c01, c02, c01, c11, c12, c02, c12, c22};
    svd3x3(cm, u, s, v);
    const float cut = args.rcond * fabsf(s[0]);
    float inv[3];
#pragma unroll
    for (int k = 0; k < 3; ++k) inv[k] = fabsf(s[k]) > cut && s[k] != 0.0f ? 1.0f / s[k] : 0.0f;
    float cp[9];
#pragma unroll
    for (int r = 0; r < 3; ++r) {
#pragma unroll
      for (int c = 0; c < 3; ++c) {
        float acc = 0.0f;
#pragma unroll
        for (int k = 0; k < 3; ++k) acc += v[3 * r + k] * inv[k] * u[3 * c + k];
        cp[3 * r + c] = acc;
      }
    }
#pragma unroll
    for (int r = 0; r < 3; ++r) {
#pragma unroll
      for (int c = 0; c < 3; ++c) {
        float acc = 0.0f;
#pragma unroll
        for (int k = 0; k < 3; ++k) acc += m[3 * k + r] * cp[3 * k + c];
        A[3 * r + c] = acc;
      }
    }
  }

  if (args.maps != nullptr) {
    float* out = args.maps + 9 * item;
#pragma unroll
    for (int k = 0; k < 9; ++k) out[k] = A[k];
  }
  if (args.residuals != nullptr) {
    float r2 = 0.0f;
    for (std::int32_t e = j0; e < j1; ++e) {
      float dp[3], dq[3];
      edge_vectors(P, Q, __ldg(args.neighbors + e), pi, qi, dp, dq);
      const float e0 = A[0] * dp[0] + A[1] * dp[1] + A[2] * dp[2] - dq[0];
      const float e1 = A[3] * dp[0] + A[4] * dp[1] + A[5] * dp[2] - dq[1];
      const float e2 = A[6] * dp[0] + A[7] * dp[1] + A[8] * dp[2] - dq[2];
      r2 += e0 * e0 + e1 * e1 + e2 * e2;
    }
    args.residuals[item] = sqrtf(r2);
  }
}

__global__ void __launch_bounds__(kFitBlock)
    fit_rotations_bare_kernel(const float* __restrict__ M, std::int64_t count,
                              float* __restrict__ R) {
  const std::int64_t m = static_cast<std::int64_t>(blockIdx.x) * kFitBlock + threadIdx.x;
  if (m >= count) return;
  float a[9], u[9], s[3], v[9], r[9];
#pragma unroll
  for (int k = 0; k < 9; ++k) a[k] = __ldg(M + 9 * m + k);
  svd3x3(a, u, s, v);
  v_ut(u, v, r);
#pragma unroll
  for (int k = 0; k < 9; ++k) R[9 * m + k] = r[k];
}

unsigned blocks_for(std::int64_t items, const char* what) {
  const std::int64_t blocks = (items + kFitBlock - 1) / kFitBlock;
  if (blocks > 0x7fffffff) {
    throw std::invalid_argument(std::string("cuda ") + what + ": " + std::to_string(items) +
                                " items exceed one launch (2^31 - 1 blocks of " +
                                std::to_string(kFitBlock) + ")");
  }
  return static_cast<unsigned>(blocks);
}

}  // namespace

void launch_fit_rotations(const FitRotationsArgs& args, cudaStream_t stream) {
  const std::int64_t items = args.num_p * args.n;
  if (items <= 0 || (args.maps == nullptr && args.residuals == nullptr)) return;
  fit_rotations_kernel<<<blocks_for(items, "fit_rotations"), kFitBlock, 0, stream>>>(args);
  check(cudaGetLastError(), "fit_rotations kernel launch");
}

void launch_fit_rotations_bare(const float* M, std::int64_t count, float* R, cudaStream_t stream) {
  if (count <= 0) return;
  fit_rotations_bare_kernel<<<blocks_for(count, "fit_rotations (bare)"), kFitBlock, 0, stream>>>(
      M, count, R);
  check(cudaGetLastError(), "fit_rotations (bare) kernel launch");
}

}  // namespace arapd::gpu::cuda
