#version 450
// Per-vertex map fits and residuals r_i (the CPU reference and the exact definitions are in
// geometry/kernels/fit_rotations.h). One invocation per (pair, vertex): item g of the whole call is
// pair g / n, vertex g % n; a dispatch covers items [first, first + count) and writes them at
// g - first of its output buffers.
//
// Per item: M = sum_j dp dq^T over the 1-ring (dp = p_i - p_j, dq = q_i - q_j, float32), plus
// C = sum_j dp dp^T and pp = trace C for similarity/affine; the 3x3 SVD in registers (the
// algorithm of geometry/kernels/svd3x3.cpp, ported: scale by max |a_ij|, 4 approximate Jacobi sweeps on
// A^T A with the quaternion accumulated, one exact one-sided Jacobi sweep on B = A V, sorting
// with sign-consistent swaps, QR by 3 Givens rotations, sigma = diag(U^T B)); then
//   rigid       R = V U^T (U, V proper, sigma_2 signed)
//   similarity  s R, s = max(sigma_0 + sigma_1 + sigma_2, 0) / pp (0 when pp = 0)
//   affine      A = M^T C^+, C^+ = V_C diag(1/sigma or 0) U_C^T, cut at rcond |sigma_0|
// and r_i = sqrt(sum_j |A dp - dq|^2) evaluated directly over the ring (not from M and C, which
// would cancel catastrophically for small residuals).
//
// Written for lavapipe/llvmpipe as much as for GPUs. There every storage-buffer load is a scalar
// loop over the SIMD lanes with mask and bounds checks (~4 ns per item per load), while a texel
// fetch is a straight gather (~1.5 ns; measured with a micro-kernel of random vec4 reads on Mesa
// 22.3 lavapipe, docs/benchmarks.md), so all inputs are read through texel buffers, each read
// one vec4 or ivec4 (points padded to xyzw, neighbours in rows of four); the first 6
// neighbours' dp, dq stay in named registers for the residual (no second pass over memory for
// rings of up to 6), and no private array is indexed at all (llvmpipe spills indexed arrays to
// memory per lane). The arithmetic is svd3x3.cpp's except that the approximate Jacobi rotations
// are normalised by inversesqrt (see rsqrt_accurate).
//
// Layout: binding 0 (samplerBuffer, rgba32f) holds P shapes p_first .. p_first + num_p - 1 then
// the Q shapes of their pairs, n points each, as xyzw (w unused); binding 1 (isamplerBuffer,
// rgba32i) the topology in rows of four int32: vertex i owns rows 2i, 2i + 1 =
// (valence, ext_row, nb0, nb1), (nb2, nb3, nb4, nb5); neighbours 6.. fill rows of four from
// ext_row; unused slots hold i itself (so dp = dq = 0); then from pairs_base the Q slot of each
// pair (pair b's Q shape is shape num_p + slot of binding 0). Bindings 2, 3 (storage buffers):
// maps (3 vec4 per item: the rows, w = 0) and residuals (1 per item). No shared memory, no
// barriers, no subgroup operations.

layout(local_size_x = 64) in;

layout(set = 0, binding = 0) uniform samplerBuffer points;
layout(set = 0, binding = 1) uniform isamplerBuffer topology;
layout(std430, set = 0, binding = 2) writeonly buffer Maps { vec4 maps[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Residuals { float residuals[]; };

// Mirrored on the host by FitPush in gpu/vulkan/fit_rotations_op.cpp.
layout(push_constant) uniform Push {
  uint n;           // points per shape
  uint num_p;       // P shapes in binding 0 (the Q slots start at point num_p n)
  uint first;       // first item of this dispatch
  uint count;       // items in this dispatch
  uint mode;        // 0 rigid, 1 similarity, 2 affine
  uint outputs;     // bit 0: write maps, bit 1: write residuals
  float rcond;      // affine only
  uint pairs_base;  // pairs start at topology row pairs_base
  uint p_first;     // pair of the first P shape in binding 0
  uint pad1;
  uint pad2;
  uint pad3;
} pc;

const float kGamma = 5.828427124746190;  // (1 + sqrt 2)^2
const float kCStar = 0.923879532511287;  // cos(pi/8)
const float kSStar = 0.382683432365090;  // sin(pi/8)
const float kTiny = 1e-30;
const int kSweeps = 4;

// rsqrt_accurate: the bit-level seed and three Newton steps, as on the CPU (the exact rotations
// of the polish and the QR need it to full float precision). The CPU's rsqrt_fast (two steps,
// ~5e-6 relative) only normalises an approximate Jacobi rotation (ch, sh), where any scale error
// multiplies S by a constant and the quaternion's norm, both harmless (quat_to_columns
// normalises): there the device's inversesqrt does it in one dependent step instead of six (on
// llvmpipe the 12 serial Newton chains were ~20% of the kernel).
float rsqrt_seed(float x) { return intBitsToFloat(0x5f375a86 - (floatBitsToInt(x) >> 1)); }
float newton_rsqrt(float x, float y) { return y * (1.5 - 0.5 * x * y * y); }
float rsqrt_accurate(float x) {
  return newton_rsqrt(x, newton_rsqrt(x, newton_rsqrt(x, rsqrt_seed(x))));
}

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
  const float w = inversesqrt(ch * ch + sh * sh);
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

// Columns c0, c1, c2 of the rotation matrix of the quaternion (w, x, y, z), any nonzero norm.
void quat_to_columns(float w, float x, float y, float z, out vec3 c0, out vec3 c1, out vec3 c2) {
  const float ww = w * w, xx = x * x, yy = y * y, zz = z * z;
  const float n2 = 1.0 / (ww + xx + yy + zz);
  const float two_n2 = 2.0 * n2;
  const float xy = x * y, xz = x * z, yz = y * z;
  const float wx = w * x, wy = w * y, wz = w * z;
  c0 = vec3((ww + xx - yy - zz) * n2, (xy + wz) * two_n2, (xz - wy) * two_n2);
  c1 = vec3((xy - wz) * two_n2, (ww - xx + yy - zz) * n2, (yz + wx) * two_n2);
  c2 = vec3((xz + wy) * two_n2, (yz - wx) * two_n2, (ww - xx - yy + zz) * n2);
}

// Swaps columns (bi, vi) and (bj, vj) of B and V where mask holds, negating the new column j
// (det V = +1).
void cond_swap_columns(bool mask, inout vec3 bi, inout vec3 bj, inout vec3 vi, inout vec3 vj,
                       inout float rho_i, inout float rho_j) {
  const vec3 b_i = bi, b_j = bj, v_i = vi, v_j = vj;
  bi = mask ? b_j : b_i;
  bj = mask ? -b_i : b_j;
  vi = mask ? v_j : v_i;
  vj = mask ? -v_i : v_j;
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

// Givens rotation (ch, sh) on rows rp and rq of R.
void givens_rows(float ch, float sh, inout vec3 rp, inout vec3 rq) {
  const float c = ch * ch - sh * sh;
  const float s = 2.0 * ch * sh;
  const vec3 p = rp, q = rq;
  rp = c * p + s * q;
  rq = c * q - s * p;
}

float dot3(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// One exact one-sided Jacobi rotation of columns bi, bj of B = A V, applied to V too.
void hestenes_rotate(inout vec3 bi, inout vec3 bj, inout vec3 vi, inout vec3 vj) {
  const float alpha = dot3(bi, bi);
  const float beta = dot3(bj, bj);
  const float gamma = dot3(bi, bj);
  const float d = alpha - beta;
  const float h2 = d * d + 4.0 * gamma * gamma;
  const float h = h2 * rsqrt_accurate(max(h2, kTiny));
  const float num = d < 0.0 ? -2.0 * gamma : 2.0 * gamma;
  const float den = abs(d) + h;
  const float t = den > kTiny ? num / max(den, kTiny) : 0.0;
  const float c = rsqrt_accurate(1.0 + t * t);
  const float s = c * t;
  const vec3 b_i = bi, b_j = bj, v_i = vi, v_j = vj;
  bi = c * b_i + s * b_j;
  bj = c * b_j - s * b_i;
  vi = c * v_i + s * v_j;
  vj = c * v_j - s * v_i;
}

// A = U diag(sigma) V^T, U and V proper rotations, sigma_2 signed. A is given by its rows
// a0, a1, a2; U and V come back as columns u0..u2, v0..v2.
void svd3x3(vec3 a0, vec3 a1, vec3 a2, out vec3 u0, out vec3 u1, out vec3 u2, out vec3 sigma,
            out vec3 v0, out vec3 v1, out vec3 v2) {
  const vec3 amax3 = max(max(abs(a0), abs(a1)), abs(a2));
  const float amax = max(max(amax3.x, amax3.y), amax3.z);
  const float scale = amax > 1e-35 ? amax : 1.0;
  const float inv_scale = 1.0 / scale;
  a0 *= inv_scale;
  a1 *= inv_scale;
  a2 *= inv_scale;

  float s00 = a0.x * a0.x + a1.x * a1.x + a2.x * a2.x;
  float s01 = a0.x * a0.y + a1.x * a1.y + a2.x * a2.y;
  float s02 = a0.x * a0.z + a1.x * a1.z + a2.x * a2.z;
  float s11 = a0.y * a0.y + a1.y * a1.y + a2.y * a2.y;
  float s12 = a0.y * a0.z + a1.y * a1.z + a2.y * a2.z;
  float s22 = a0.z * a0.z + a1.z * a1.z + a2.z * a2.z;
  float qw = 1.0, qx = 0.0, qy = 0.0, qz = 0.0;
  for (int sweep = 0; sweep < kSweeps; ++sweep) {
    jacobi_conjugate(s00, s11, s01, s12, s02, qx, qy, qz, qw);
    jacobi_conjugate(s11, s22, s12, s02, s01, qy, qz, qx, qw);
    jacobi_conjugate(s22, s00, s02, s01, s12, qz, qx, qy, qw);
  }
  quat_to_columns(qw, qx, qy, qz, v0, v1, v2);

  // Columns of B = A V.
  vec3 b0 = vec3(dot3(a0, v0), dot3(a1, v0), dot3(a2, v0));
  vec3 b1 = vec3(dot3(a0, v1), dot3(a1, v1), dot3(a2, v1));
  vec3 b2 = vec3(dot3(a0, v2), dot3(a1, v2), dot3(a2, v2));
  hestenes_rotate(b0, b1, v0, v1);
  hestenes_rotate(b1, b2, v1, v2);
  hestenes_rotate(b0, b2, v0, v2);
  float rho0 = dot3(b0, b0);
  float rho1 = dot3(b1, b1);
  float rho2 = dot3(b2, b2);
  cond_swap_columns(rho0 < rho1, b0, b1, v0, v1, rho0, rho1);
  cond_swap_columns(rho0 < rho2, b0, b2, v0, v2, rho0, rho2);
  cond_swap_columns(rho1 < rho2, b1, b2, v1, v2, rho1, rho2);

  // QR of B by rows r0..r2.
  vec3 r0 = vec3(b0.x, b1.x, b2.x);
  vec3 r1 = vec3(b0.y, b1.y, b2.y);
  vec3 r2 = vec3(b0.z, b1.z, b2.z);
  float ch, sh;
  qr_givens(r0.x, r1.x, ch, sh);
  givens_rows(ch, sh, r0, r1);
  float uw = ch, ux = 0.0, uy = 0.0, uz = sh;
  qr_givens(r0.x, r2.x, ch, sh);
  givens_rows(ch, sh, r0, r2);
  quat_mul_axis(uz, ux, uy, uw, ch, -sh);  // plane (0, 2) is anti-cyclic: axis -e_y
  qr_givens(r1.y, r2.y, ch, sh);
  givens_rows(ch, sh, r1, r2);
  quat_mul_axis(uy, uz, ux, uw, ch, sh);
  quat_to_columns(uw, ux, uy, uz, u0, u1, u2);

  sigma = scale * vec3(dot3(u0, b0), dot3(u1, b1), dot3(u2, b2));
}

vec3 point(uint shape, int i) { return texelFetch(points, int(shape * pc.n) + i).xyz; }
ivec4 topology_row(uint row) { return texelFetch(topology, int(row)); }

// Adds the edge (dp, dq) to M (rows m0..m2), or dp to C (rigid fits skip C, which only
// similarity and affine read).
#define ACCUMULATE_M(dp, dq)                 \
  m0 += dp.x * dq;                           \
  m1 += dp.y * dq;                           \
  m2 += dp.z * dq
#define ACCUMULATE_C(dp)                     \
  c00 += dp.x * dp.x;                        \
  c01 += dp.x * dp.y;                        \
  c02 += dp.x * dp.z;                        \
  c11 += dp.y * dp.y;                        \
  c12 += dp.y * dp.z;                        \
  c22 += dp.z * dp.z
#define ACCUMULATE(dp, dq) \
  ACCUMULATE_M(dp, dq);    \
  ACCUMULATE_C(dp)

// |A dp - dq|^2 with A by rows A0..A2.
#define EDGE_ERROR(dp, dq) \
  (sq(dot3(A0, dp) - dq.x) + sq(dot3(A1, dp) - dq.y) + sq(dot3(A2, dp) - dq.z))

float sq(float x) { return x * x; }

void main() {
  const uint local = gl_GlobalInvocationID.x;
  if (local >= pc.count) return;
  const uint item = pc.first + local;
  const uint pair = item / pc.n;
  const int i = int(item % pc.n);
  const uint pb = pair - pc.p_first;
  const uint qb = pc.num_p + uint(topology_row(pc.pairs_base + pair / 4u)[pair % 4u]);
  const vec3 pi = point(pb, i), qi = point(qb, i);
  const ivec4 head = topology_row(2u * uint(i));
  const int valence = head.x;
  const uint ext_row = uint(head.y);

  // Slots 0..5 (rows 2i, 2i + 1): dp, dq of slot k; unused slots hold i, so dp = dq = 0 there
  // without a branch (on llvmpipe a fetch costs all lanes whenever any lane needs it, so
  // skipping the fetches for short rings saved less than the branches cost).
  const ivec4 nb = topology_row(2u * uint(i) + 1u);
  const vec3 dp0 = pi - point(pb, head.z), dq0 = qi - point(qb, head.z);
  const vec3 dp1 = pi - point(pb, head.w), dq1 = qi - point(qb, head.w);
  const vec3 dp2 = pi - point(pb, nb.x), dq2 = qi - point(qb, nb.x);
  const vec3 dp3 = pi - point(pb, nb.y), dq3 = qi - point(qb, nb.y);
  const vec3 dp4 = pi - point(pb, nb.z), dq4 = qi - point(qb, nb.z);
  const vec3 dp5 = pi - point(pb, nb.w), dq5 = qi - point(qb, nb.w);

  vec3 m0 = vec3(0.0), m1 = vec3(0.0), m2 = vec3(0.0);
  float c00 = 0.0, c01 = 0.0, c02 = 0.0, c11 = 0.0, c12 = 0.0, c22 = 0.0;
  ACCUMULATE_M(dp0, dq0);
  ACCUMULATE_M(dp1, dq1);
  ACCUMULATE_M(dp2, dq2);
  ACCUMULATE_M(dp3, dq3);
  ACCUMULATE_M(dp4, dq4);
  ACCUMULATE_M(dp5, dq5);
  if (pc.mode != 0u) {
    ACCUMULATE_C(dp0);
    ACCUMULATE_C(dp1);
    ACCUMULATE_C(dp2);
    ACCUMULATE_C(dp3);
    ACCUMULATE_C(dp4);
    ACCUMULATE_C(dp5);
  }
  // Rings longer than 6: the rows from ext_row (padding contributes zero).
  for (int k = 6; k < valence; k += 4) {
    const ivec4 nr = topology_row(ext_row + uint(k - 6) / 4u);
    vec3 dp = pi - point(pb, nr.x), dq = qi - point(qb, nr.x);
    ACCUMULATE(dp, dq);
    dp = pi - point(pb, nr.y);
    dq = qi - point(qb, nr.y);
    ACCUMULATE(dp, dq);
    dp = pi - point(pb, nr.z);
    dq = qi - point(qb, nr.z);
    ACCUMULATE(dp, dq);
    dp = pi - point(pb, nr.w);
    dq = qi - point(qb, nr.w);
    ACCUMULATE(dp, dq);
  }

  // One SVD per item: of M (rigid, similarity) or of C (affine); uniform across a dispatch.
  const bool affine = pc.mode == 2u;
  vec3 u0, u1, u2, s, v0, v1, v2;
  svd3x3(affine ? vec3(c00, c01, c02) : m0, affine ? vec3(c01, c11, c12) : m1,
         affine ? vec3(c02, c12, c22) : m2, u0, u1, u2, s, v0, v1, v2);
  // Rows A0..A2 of the map.
  vec3 A0, A1, A2;
  if (!affine) {
    // R = V U^T: row r = sum_k V[r][k] u_k^T.
    A0 = v0.x * u0 + v1.x * u1 + v2.x * u2;
    A1 = v0.y * u0 + v1.y * u1 + v2.y * u2;
    A2 = v0.z * u0 + v1.z * u1 + v2.z * u2;
    if (pc.mode == 1u) {
      const float pp = c00 + c11 + c22;
      const float tr = s.x + s.y + s.z;
      const float scale = pp > 0.0 ? max(tr, 0.0) / pp : 0.0;
      A0 *= scale;
      A1 *= scale;
      A2 *= scale;
    }
  } else {
    const float cut = pc.rcond * abs(s.x);
    const vec3 inv = vec3(abs(s.x) > cut && s.x != 0.0 ? 1.0 / s.x : 0.0,
                          abs(s.y) > cut && s.y != 0.0 ? 1.0 / s.y : 0.0,
                          abs(s.z) > cut && s.z != 0.0 ? 1.0 / s.z : 0.0);
    // C^+ = V diag(inv) U^T by rows, then A = M^T C^+: row r = sum_k M[k][r] C^+ row k.
    const vec3 cp0 = (v0.x * inv.x) * u0 + (v1.x * inv.y) * u1 + (v2.x * inv.z) * u2;
    const vec3 cp1 = (v0.y * inv.x) * u0 + (v1.y * inv.y) * u1 + (v2.y * inv.z) * u2;
    const vec3 cp2 = (v0.z * inv.x) * u0 + (v1.z * inv.y) * u1 + (v2.z * inv.z) * u2;
    A0 = m0.x * cp0 + m1.x * cp1 + m2.x * cp2;
    A1 = m0.y * cp0 + m1.y * cp1 + m2.y * cp2;
    A2 = m0.z * cp0 + m1.z * cp1 + m2.z * cp2;
  }

  if ((pc.outputs & 1u) != 0u) {
    // Rows padded to vec4: three stores instead of nine (each a per-lane loop on llvmpipe).
    maps[3u * local] = vec4(A0, 0.0);
    maps[3u * local + 1u] = vec4(A1, 0.0);
    maps[3u * local + 2u] = vec4(A2, 0.0);
  }
  if ((pc.outputs & 2u) != 0u) {
    float r2 = EDGE_ERROR(dp0, dq0);
    r2 += EDGE_ERROR(dp1, dq1);
    r2 += EDGE_ERROR(dp2, dq2);
    r2 += EDGE_ERROR(dp3, dq3);
    r2 += EDGE_ERROR(dp4, dq4);
    r2 += EDGE_ERROR(dp5, dq5);
    for (int k = 6; k < valence; k += 4) {
      const ivec4 nr = topology_row(ext_row + uint(k - 6) / 4u);
      vec3 dp = pi - point(pb, nr.x), dq = qi - point(qb, nr.x);
      r2 += EDGE_ERROR(dp, dq);
      dp = pi - point(pb, nr.y);
      dq = qi - point(qb, nr.y);
      r2 += EDGE_ERROR(dp, dq);
      dp = pi - point(pb, nr.z);
      dq = qi - point(qb, nr.z);
      r2 += EDGE_ERROR(dp, dq);
      dp = pi - point(pb, nr.w);
      dq = qi - point(qb, nr.w);
      r2 += EDGE_ERROR(dp, dq);
    }
    residuals[local] = sqrt(r2);
  }
}
