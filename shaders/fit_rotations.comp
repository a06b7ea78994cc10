#version 450
// Per-vertex map fits and residuals r_i (the CPU reference and the exact definitions are in
// geometry/fit_rotations.h). One invocation per (pair, vertex): item g of the whole call is
// pair g / n, vertex g % n; a dispatch covers items [first, first + count) and writes them at
// g - first of its output buffers.
//
// Per item: M = sum_j dp dq^T over the CSR 1-ring (dp = p_i - p_j, dq = q_i - q_j, float32),
// plus C = sum_j dp dp^T and pp = trace C for similarity/affine; the 3x3 SVD in registers (the
// algorithm of geometry/svd3x3.cpp, ported: scale by max |a_ij|, 4 approximate Jacobi sweeps on
// A^T A with the quaternion accumulated, one exact one-sided Jacobi sweep on B = A V, sorting
// with sign-consistent swaps, QR by 3 Givens rotations, sigma = diag(U^T B)); then
//   rigid       R = V U^T (U, V proper, sigma_2 signed)
//   similarity  s R, s = max(sigma_0 + sigma_1 + sigma_2, 0) / pp (0 when pp = 0)
//   affine      A = M^T C^+, C^+ = V_C diag(1/sigma or 0) U_C^T, cut at rcond |sigma_0|
// and r_i = sqrt(sum_j |A dp - dq|^2) evaluated directly over a second pass of the ring.
//
// Layout: binding 0 holds P (B shapes) then the Q set (T shapes), packed xyz float32, n points
// each; binding 1 the int32 words [CSR offsets (n + 1) | neighbours | pairs (B)]; bindings 2, 3
// maps (9 floats per item, row-major) and residuals (1 per item). No shared memory, no
// barriers, no subgroup operations.

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Points { float points[]; };
layout(std430, set = 0, binding = 1) readonly buffer Topology { int topology[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Maps { float maps[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Residuals { float residuals[]; };

// Mirrored on the host by FitPush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint n;           // points per shape
  uint num_p;       // B, P shapes (Q starts at point B n)
  uint first;       // first item of this dispatch
  uint count;       // items in this dispatch
  uint mode;        // 0 rigid, 1 similarity, 2 affine
  uint outputs;     // bit 0: write maps, bit 1: write residuals
  float rcond;      // affine only
  uint nbr_base;    // neighbours start at topology[nbr_base] (= n + 1)
  uint pairs_base;  // pairs start at topology[pairs_base]
  uint pad0;
  uint pad1;
  uint pad2;
} pc;

const float kGamma = 5.828427124746190;  // (1 + sqrt 2)^2
const float kCStar = 0.923879532511287;  // cos(pi/8)
const float kSStar = 0.382683432365090;  // sin(pi/8)
const float kTiny = 1e-30;
const int kSweeps = 4;

// rsqrt by the bit-level seed and Newton steps, as on the CPU.
float rsqrt_seed(float x) { return intBitsToFloat(0x5f375a86 - (floatBitsToInt(x) >> 1)); }
float newton_rsqrt(float x, float y) { return y * (1.5 - 0.5 * x * y * y); }
float rsqrt_fast(float x) { return newton_rsqrt(x, newton_rsqrt(x, rsqrt_seed(x))); }
float rsqrt_accurate(float x) { return newton_rsqrt(x, rsqrt_fast(x)); }

// q <- q * (ch, sh e_k) for a cyclic (p, q, k).
void quat_mul_axis(inout float qp, inout float qq, inout float qk, inout float qw, float ch,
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
void jacobi_conjugate(inout float spp, inout float sqq, inout float spq, inout float sqk,
                      inout float skp, inout float qp, inout float qq, inout float qk,
                      inout float qw) {
  float ch = 2.0 * (spp - sqq);
  float sh = spq;
  const bool approx_ok = kGamma * sh * sh < ch * ch;
  const float w = rsqrt_fast(ch * ch + sh * sh);
  ch = approx_ok ? w * ch : kCStar;
  sh = approx_ok ? w * sh : kSStar;
  const bool done = spq * spq < kTiny;
  ch = done ? 1.0 : ch;
  sh = done ? 0.0 : sh;
  const float c = ch * ch - sh * sh;
  const float s = 2.0 * ch * sh;
  const float cc = c * c, ss = s * s, cs = c * s;
  const float npp = cc * spp + 2.0 * cs * spq + ss * sqq;
  const float nqq = ss * spp - 2.0 * cs * spq + cc * sqq;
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
void quat_to_matrix(float w, float x, float y, float z, out float m[9]) {
  const float ww = w * w, xx = x * x, yy = y * y, zz = z * z;
  const float n2 = 1.0 / (ww + xx + yy + zz);
  const float two_n2 = 2.0 * n2;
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
void cond_swap_columns(bool mask, int i, int j, inout float b[9], inout float v[9],
                       inout float rho_i, inout float rho_j) {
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
void qr_givens(float a1, float a2, out float ch, out float sh) {
  const float r2 = a1 * a1 + a2 * a2;
  const float rho = r2 * rsqrt_accurate(max(r2, kTiny));
  const float h = r2 > kTiny ? a2 : 0.0;
  const float g = abs(a1) + max(rho, 1e-15);
  const bool neg = a1 < 0.0;
  ch = neg ? h : g;
  sh = neg ? g : h;
  const float w = rsqrt_accurate(ch * ch + sh * sh);
  ch *= w;
  sh *= w;
}

// Givens rotation (ch, sh) on rows p and q of B, columns from first_col on.
void givens_rows(float ch, float sh, int p, int q, int first_col, inout float b[9]) {
  const float c = ch * ch - sh * sh;
  const float s = 2.0 * ch * sh;
  for (int j = first_col; j < 3; ++j) {
    const float bp = b[3 * p + j], bq = b[3 * q + j];
    b[3 * p + j] = c * bp + s * bq;
    b[3 * q + j] = c * bq - s * bp;
  }
}

// One exact one-sided Jacobi rotation of columns i and j of B = A V, applied to V too.
void hestenes_rotate(int i, int j, inout float b[9], inout float v[9]) {
  const float alpha = b[i] * b[i] + b[3 + i] * b[3 + i] + b[6 + i] * b[6 + i];
  const float beta = b[j] * b[j] + b[3 + j] * b[3 + j] + b[6 + j] * b[6 + j];
  const float gamma = b[i] * b[j] + b[3 + i] * b[3 + j] + b[6 + i] * b[6 + j];
  const float d = alpha - beta;
  const float h2 = d * d + 4.0 * gamma * gamma;
  const float h = h2 * rsqrt_accurate(max(h2, kTiny));
  const float num = d < 0.0 ? -2.0 * gamma : 2.0 * gamma;
  const float den = abs(d) + h;
  const float t = den > kTiny ? num / max(den, kTiny) : 0.0;
  const float c = rsqrt_accurate(1.0 + t * t);
  const float s = c * t;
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
void svd3x3(const float a_in[9], out float u[9], out float sigma[3], out float v[9]) {
  float amax = abs(a_in[0]);
  for (int k = 1; k < 9; ++k) amax = max(amax, abs(a_in[k]));
  const float scale = amax > 1e-35 ? amax : 1.0;
  const float inv_scale = 1.0 / scale;
  float a[9];
  for (int k = 0; k < 9; ++k) a[k] = a_in[k] * inv_scale;

  float s00 = a[0] * a[0] + a[3] * a[3] + a[6] * a[6];
  float s01 = a[0] * a[1] + a[3] * a[4] + a[6] * a[7];
  float s02 = a[0] * a[2] + a[3] * a[5] + a[6] * a[8];
  float s11 = a[1] * a[1] + a[4] * a[4] + a[7] * a[7];
  float s12 = a[1] * a[2] + a[4] * a[5] + a[7] * a[8];
  float s22 = a[2] * a[2] + a[5] * a[5] + a[8] * a[8];
  float qw = 1.0, qx = 0.0, qy = 0.0, qz = 0.0;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    jacobi_conjugate(s00, s11, s01, s12, s02, qx, qy, qz, qw);
    jacobi_conjugate(s11, s22, s12, s02, s01, qy, qz, qx, qw);
    jacobi_conjugate(s22, s00, s02, s01, s12, qz, qx, qy, qw);
  }
  quat_to_matrix(qw, qx, qy, qz, v);

  float b[9];
  for (int r = 0; r < 3; ++r) {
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
  for (int k = 0; k < 9; ++k) r[k] = b[k];
  float ch, sh;
  qr_givens(r[0], r[3], ch, sh);
  givens_rows(ch, sh, 0, 1, 0, r);
  float uw = ch, ux = 0.0, uy = 0.0, uz = sh;
  qr_givens(r[0], r[6], ch, sh);
  givens_rows(ch, sh, 0, 2, 0, r);
  quat_mul_axis(uz, ux, uy, uw, ch, -sh);  // plane (0, 2) is anti-cyclic: axis -e_y
  qr_givens(r[4], r[7], ch, sh);
  givens_rows(ch, sh, 1, 2, 1, r);
  quat_mul_axis(uy, uz, ux, uw, ch, sh);
  quat_to_matrix(uw, ux, uy, uz, u);

  for (int c = 0; c < 3; ++c) {
    sigma[c] = scale * (u[c] * b[c] + u[3 + c] * b[3 + c] + u[6 + c] * b[6 + c]);
  }
}

vec3 point(uint shape, int i) {
  const uint k = 3u * (shape * pc.n + uint(i));
  return vec3(points[k], points[k + 1u], points[k + 2u]);
}

void main() {
  const uint local = gl_GlobalInvocationID.x;
  if (local >= pc.count) return;
  const uint item = pc.first + local;
  const uint pb = item / pc.n;
  const int i = int(item % pc.n);
  const uint qb = pc.num_p + uint(topology[pc.pairs_base + pb]);
  const vec3 pi = point(pb, i), qi = point(qb, i);
  const int j0 = topology[i], j1 = topology[i + 1];

  float m[9];
  for (int k = 0; k < 9; ++k) m[k] = 0.0;
  float c00 = 0.0, c01 = 0.0, c02 = 0.0, c11 = 0.0, c12 = 0.0, c22 = 0.0;
  for (int e = j0; e < j1; ++e) {
    const int j = topology[pc.nbr_base + uint(e)];
    const vec3 dp = pi - point(pb, j), dq = qi - point(qb, j);
    for (int r = 0; r < 3; ++r) {
      m[3 * r] += dp[r] * dq.x;
      m[3 * r + 1] += dp[r] * dq.y;
      m[3 * r + 2] += dp[r] * dq.z;
    }
    c00 += dp.x * dp.x;
    c01 += dp.x * dp.y;
    c02 += dp.x * dp.z;
    c11 += dp.y * dp.y;
    c12 += dp.y * dp.z;
    c22 += dp.z * dp.z;
  }

  float A[9], u[9], s[3], v[9];
  if (pc.mode != 2u) {
    svd3x3(m, u, s, v);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        A[3 * r + c] = v[3 * r] * u[3 * c] + v[3 * r + 1] * u[3 * c + 1] +
                       v[3 * r + 2] * u[3 * c + 2];
      }
    }
    if (pc.mode == 1u) {
      const float pp = c00 + c11 + c22;
      const float tr = s[0] + s[1] + s[2];
      const float scale = pp > 0.0 ? max(tr, 0.0) / pp : 0.0;
      for (int k = 0; k < 9; ++k) A[k] *= scale;
    }
  } else {
    const float cm[9] = float[9](c00, c01, c02, c01, c11, c12, c02, c12, c22);
    svd3x3(cm, u, s, v);
    const float cut = pc.rcond * abs(s[0]);
    float inv[3];
    for (int k = 0; k < 3; ++k) inv[k] = abs(s[k]) > cut && s[k] != 0.0 ? 1.0 / s[k] : 0.0;
    float cp[9];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        float acc = 0.0;
        for (int k = 0; k < 3; ++k) acc += v[3 * r + k] * inv[k] * u[3 * c + k];
        cp[3 * r + c] = acc;
      }
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        float acc = 0.0;
        for (int k = 0; k < 3; ++k) acc += m[3 * k + r] * cp[3 * k + c];
        A[3 * r + c] = acc;
      }
    }
  }

  if ((pc.outputs & 1u) != 0u) {
    for (int k = 0; k < 9; ++k) maps[9u * local + uint(k)] = A[k];
  }
  if ((pc.outputs & 2u) != 0u) {
    float r2 = 0.0;
    for (int e = j0; e < j1; ++e) {
      const int j = topology[pc.nbr_base + uint(e)];
      const vec3 dp = pi - point(pb, j), dq = qi - point(qb, j);
      const float e0 = A[0] * dp.x + A[1] * dp.y + A[2] * dp.z - dq.x;
      const float e1 = A[3] * dp.x + A[4] * dp.y + A[5] * dp.z - dq.y;
      const float e2 = A[6] * dp.x + A[7] * dp.y + A[8] * dp.z - dq.z;
      r2 += e0 * e0 + e1 * e1 + e2 * e2;
    }
    residuals[local] = sqrt(r2);
  }
}
