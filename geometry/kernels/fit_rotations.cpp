#include "geometry/kernels/fit_rotations.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <omp.h>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "geometry/core/error.h"
#include "geometry/kernels/svd3x3.h"

namespace arapd::geometry {
namespace {

// Vertices per task: the structure-of-arrays scratch of one block stays in L1.
constexpr int kBlock = 128;
// Vertices per lane group of the ring loops: one AVX-512 register of floats (two AVX2 ones).
constexpr int kGroup = 16;
static_assert(kBlock % kGroup == 0, "groups tile a block");

#define ARAPD_FIT_INLINE inline __attribute__((always_inline))

// Per-thread scratch of one block, structure of arrays (entry k of vertex l at x[k][l]).
struct Block {
  float M[9][kBlock];  // sum dp dq^T
  float C[9][kBlock];  // sum dp dp^T (affine only)
  float pp[kBlock];    // sum |dp|^2 (similarity and affine only)
  float U[9][kBlock];  // SVD of M (or of C for affine)
  float S[3][kBlock];
  float V[9][kBlock];
  float A[9][kBlock];  // fitted map
  // Edge vectors of the block, saved by the M build for the residual: for lane group g and ring
  // slot k, dp then dq, [6][kGroup] floats at edges[edge_offset[g] + 6 * kGroup * k]. Slots past
  // a vertex's degree hold zeros.
  std::vector<float> edges;
  int edge_offset[kBlock / kGroup + 1];
  int degree_max[kBlock / kGroup];  // largest ring in each group
};

template <int N>
void pointers(float (&x)[N][kBlock], float* (&out)[N]) {
  for (int k = 0; k < N; ++k) out[k] = x[k];
}
template <int N>
void const_pointers(float (&x)[N][kBlock], const float* (&out)[N]) {
  for (int k = 0; k < N; ++k) out[k] = x[k];
}

// M_i = sum_j (p_i - p_j)(q_i - q_j)^T (eq. Eq:Deformation:i), plus C_i = sum_j dp dp^T when
// with_c, for the kGroup vertices [v0 + l0, v0 + l0 + kGroup) (lanes past count repeat vertex v0
// and are never read). Lanes run over vertices and the loop over ring slots: a vertex whose ring
// is shorter uses itself as the missing neighbour, whose dp = dq = 0 adds nothing. The edge
// vectors are gathered once and saved for the residual.
ARAPD_FIT_INLINE void build_group(const float* p, const float* q, const Adjacency& adj, Index v0,
                                  int l0, int count, bool with_c, Block& w, int g) {
  Index vi[kGroup], first[kGroup], deg[kGroup];
  int dmax = 0;
  for (int l = 0; l < kGroup; ++l) {
    vi[l] = l0 + l < count ? v0 + l0 + l : v0;
    first[l] = adj.offsets[vi[l]];
    deg[l] = l0 + l < count ? adj.offsets[vi[l] + 1] - first[l] : 0;
    dmax = std::max(dmax, static_cast<int>(deg[l]));
  }
  w.degree_max[g] = dmax;
  w.edge_offset[g + 1] = w.edge_offset[g] + 6 * kGroup * dmax;
  if (w.edges.size() < static_cast<std::size_t>(w.edge_offset[g + 1])) {
    w.edges.resize(2 * static_cast<std::size_t>(w.edge_offset[g + 1]));
  }
  float pi[3][kGroup], qi[3][kGroup];
  for (int l = 0; l < kGroup; ++l) {
    for (int c = 0; c < 3; ++c) {
      pi[c][l] = p[3 * vi[l] + c];
      qi[c][l] = q[3 * vi[l] + c];
    }
  }
  float m[9][kGroup] = {}, cc[6][kGroup] = {};
  const Index* nbr = adj.neighbors.data();
  for (int k = 0; k < dmax; ++k) {
    float(*d)[kGroup] =
        reinterpret_cast<float(*)[kGroup]>(w.edges.data() + w.edge_offset[g] + 6 * kGroup * k);
    for (int l = 0; l < kGroup; ++l) {
      const Index j = k < deg[l] ? nbr[first[l] + k] : vi[l];
      for (int c = 0; c < 3; ++c) {
        d[c][l] = pi[c][l] - p[3 * j + c];
        d[3 + c][l] = qi[c][l] - q[3 * j + c];
      }
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        for (int l = 0; l < kGroup; ++l) m[3 * r + c][l] += d[r][l] * d[3 + c][l];
      }
    }
    if (!with_c) continue;
    for (int l = 0; l < kGroup; ++l) {
      cc[0][l] += d[0][l] * d[0][l];
      cc[1][l] += d[0][l] * d[1][l];
      cc[2][l] += d[0][l] * d[2][l];
      cc[3][l] += d[1][l] * d[1][l];
      cc[4][l] += d[1][l] * d[2][l];
      cc[5][l] += d[2][l] * d[2][l];
    }
  }
  for (int k = 0; k < 9; ++k) std::copy_n(m[k], kGroup, w.M[k] + l0);
  if (!with_c) return;
  for (int l = 0; l < kGroup; ++l) {
    w.pp[l0 + l] = cc[0][l] + cc[3][l] + cc[5][l];
    w.C[0][l0 + l] = cc[0][l];
    w.C[1][l0 + l] = w.C[3][l0 + l] = cc[1][l];
    w.C[2][l0 + l] = w.C[6][l0 + l] = cc[2][l];
    w.C[4][l0 + l] = cc[3][l];
    w.C[5][l0 + l] = w.C[7][l0 + l] = cc[4][l];
    w.C[8][l0 + l] = cc[5][l];
  }
}

// r_i^2 = sum_j |A dp - dq|^2 over the saved edge vectors of group g (zero slots add nothing).
// Evaluated directly: the shortcut |dp|^2 + |dq|^2 - 2 trace(R M) cancels catastrophically in
// float32 for well-fitting rings (r_i error ~ 3e-4 l_i).
ARAPD_FIT_INLINE void residual_group(const Block& w, int g, int l0, float (&r2)[kGroup]) {
  float a[9][kGroup];
  for (int k = 0; k < 9; ++k) std::copy_n(w.A[k] + l0, kGroup, a[k]);
  for (int l = 0; l < kGroup; ++l) r2[l] = 0.f;
  for (int k = 0; k < w.degree_max[g]; ++k) {
    const float(*d)[kGroup] = reinterpret_cast<const float(*)[kGroup]>(
        w.edges.data() + w.edge_offset[g] + 6 * kGroup * k);
    for (int l = 0; l < kGroup; ++l) {
      const float e0 = a[0][l] * d[0][l] + a[1][l] * d[1][l] + a[2][l] * d[2][l] - d[3][l];
      const float e1 = a[3][l] * d[0][l] + a[4][l] * d[1][l] + a[5][l] * d[2][l] - d[4][l];
      const float e2 = a[6][l] * d[0][l] + a[7][l] * d[1][l] + a[8][l] * d[2][l] - d[5][l];
      r2[l] += e0 * e0 + e1 * e1 + e2 * e2;
    }
  }
}

// Fits vertices [v0, v0 + count) of one pair (p, q: n by 3 float arrays). Force-inlined into one
// entry point per SimdLevel, so that the lane loops vectorize for that instruction set.
ARAPD_FIT_INLINE void fit_block(const float* p, const float* q, const Adjacency& adj, Index v0,
                                int count, const FitRotationsOptions& options, Block& w,
                                float* maps, float* residuals) {
  const bool affine = options.mode == FitMode::kAffine;
  const int groups = (count + kGroup - 1) / kGroup;
  w.edge_offset[0] = 0;
  for (int g = 0; g < groups; ++g) {
    build_group(p, q, adj, v0, g * kGroup, count, options.mode != FitMode::kRigid, w, g);
  }

  const float *in[9], *cin[9];
  float *u[9], *v[9], *s[3];
  const_pointers(w.M, in);
  const_pointers(w.C, cin);
  pointers(w.U, u);
  pointers(w.V, v);
  pointers(w.S, s);
  if (!affine) {
    svd3x3(count, in, u, s, v, options.simd);
    // R = V U^T maximizes trace(R M) over SO(3) (U, V proper, sigma_2 signed).
    for (int r = 0; r < 3; ++r) {
      for (int cc = 0; cc < 3; ++cc) {
        float* out = w.A[3 * r + cc];
        const float *v0r = w.V[3 * r], *v1r = w.V[3 * r + 1], *v2r = w.V[3 * r + 2];
        const float *u0c = w.U[3 * cc], *u1c = w.U[3 * cc + 1], *u2c = w.U[3 * cc + 2];
        for (int l = 0; l < count; ++l) {
          out[l] = v0r[l] * u0c[l] + v1r[l] * u1c[l] + v2r[l] * u2c[l];
        }
      }
    }
    if (options.mode == FitMode::kSimilarity) {
      // s* = <R P, Q> / |P|^2 = trace(R M) / sum |dp|^2 = (sigma_0 + sigma_1 + sigma_2) / pp.
      for (int l = 0; l < count; ++l) {
        const float tr = w.S[0][l] + w.S[1][l] + w.S[2][l];
        const float scale = w.pp[l] > 0.f ? std::max(tr, 0.f) / w.pp[l] : 0.f;
        for (int k = 0; k < 9; ++k) w.A[k][l] *= scale;
      }
    }
  } else {
    // A = M^T C^+, C^+ = V_C diag(1 / sigma or 0) U_C^T.
    svd3x3(count, cin, u, s, v, options.simd);
    const float rcond = static_cast<float>(options.affine_rcond);
    for (int l = 0; l < count; ++l) {
      const float cut = rcond * std::abs(w.S[0][l]);
      float inv[3];
      for (int k = 0; k < 3; ++k) {
        const float sk = w.S[k][l];
        inv[k] = std::abs(sk) > cut && sk != 0.f ? 1.f / sk : 0.f;
      }
      float cp[9];
      for (int r = 0; r < 3; ++r) {
        for (int cc = 0; cc < 3; ++cc) {
          float acc = 0;
          for (int k = 0; k < 3; ++k) acc += w.V[3 * r + k][l] * inv[k] * w.U[3 * cc + k][l];
          cp[3 * r + cc] = acc;
        }
      }
      for (int r = 0; r < 3; ++r) {
        for (int cc = 0; cc < 3; ++cc) {
          float acc = 0;
          for (int k = 0; k < 3; ++k) acc += w.M[3 * k + r][l] * cp[3 * k + cc];
          w.A[3 * r + cc][l] = acc;
        }
      }
    }
  }

  if (maps) {
    for (int l = 0; l < count; ++l) {
      float* out = maps + 9 * static_cast<std::int64_t>(v0 + l);
      for (int k = 0; k < 9; ++k) out[k] = w.A[k][l];
    }
  }
  if (!residuals) return;
  for (int g = 0; g < groups; ++g) {
    float r2[kGroup];
    residual_group(w, g, g * kGroup, r2);
    const int lanes = std::min(kGroup, count - g * kGroup);
    for (int l = 0; l < lanes; ++l) residuals[v0 + g * kGroup + l] = std::sqrt(r2[l]);
  }
}

// Entry points per SimdLevel over tasks [t0, t1) of (pair, block); see fit_rotations below.
struct Tasks {
  const ShapeStackView& P;
  const ShapeStackView& Q;
  const std::vector<Index>& pairs;
  const Adjacency& adjacency;
  const FitRotationsOptions& options;
  float* maps;
  float* residuals;
  std::int64_t blocks;  // blocks per pair
};

ARAPD_FIT_INLINE void run_tasks(const Tasks& t, std::int64_t t0, std::int64_t t1, Block& w) {
  const std::int64_t n = t.P.num_points;
  for (std::int64_t task = t0; task < t1; ++task) {
    const std::int64_t b = task / t.blocks;
    const Index v0 = static_cast<Index>((task % t.blocks) * kBlock);
    const int count = static_cast<int>(std::min<std::int64_t>(kBlock, n - v0));
    fit_block(t.P.shape(b), t.Q.shape(t.pairs[b]), t.adjacency, v0, count, t.options, w,
              t.maps ? t.maps + 9 * n * b : nullptr, t.residuals ? t.residuals + n * b : nullptr);
  }
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma"))) void run_tasks_avx512(
    const Tasks& t, std::int64_t t0, std::int64_t t1, Block& w) {
  run_tasks(t, t0, t1, w);
}

__attribute__((target("avx2,fma"))) void run_tasks_avx2(const Tasks& t, std::int64_t t0,
                                                        std::int64_t t1, Block& w) {
  run_tasks(t, t0, t1, w);
}

void run_tasks_default(const Tasks& t, std::int64_t t0, std::int64_t t1, Block& w) {
  run_tasks(t, t0, t1, w);
}

void check_sizes(const char* what, std::int64_t n, const Adjacency& adjacency) {
  if (n != adjacency.num_vertices()) {
    throw InputError(std::string("fit_rotations: ") + what + " has " + std::to_string(n) +
                     " points per shape, the adjacency has " +
                     std::to_string(adjacency.num_vertices()) + " vertices");
  }
}

}  // namespace

void fit_rotations(const ShapeStackView& P, const ShapeStackView& Q,
                   const std::vector<Index>& pairs, const Adjacency& adjacency,
                   const FitRotationsOptions& options, float* maps, float* residuals) {
  check_sizes("P", P.num_points, adjacency);
  check_sizes("Q", Q.num_points, adjacency);
  if (static_cast<std::int64_t>(pairs.size()) != P.num_shapes) {
    throw InputError("fit_rotations: pairs has " + std::to_string(pairs.size()) +
                     " entries, expected one per P shape (" + std::to_string(P.num_shapes) + ")");
  }
  for (std::size_t b = 0; b < pairs.size(); ++b) {
    if (pairs[b] < 0 || pairs[b] >= Q.num_shapes) {
      throw InputError("fit_rotations: pairs[" + std::to_string(b) +
                       "] = " + std::to_string(pairs[b]) + ", expected [0, " +
                       std::to_string(Q.num_shapes) + ")");
    }
  }
  if (!(options.affine_rcond >= 0 && options.affine_rcond < 1)) {
    throw InputError("fit_rotations: affine_rcond must be in [0, 1)");
  }
  if (options.simd > hardware_simd_level()) {
    throw InputError(std::string("fit_rotations: SIMD level ") + simd_level_name(options.simd) +
                     " requested, this CPU supports up to " +
                     simd_level_name(hardware_simd_level()));
  }
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;
  const std::int64_t blocks = (n + kBlock - 1) / kBlock;
  const std::int64_t tasks = P.num_shapes * blocks;
  const Tasks work{P, Q, pairs, adjacency, options, maps, residuals, blocks};
#pragma omp parallel
  {
    Block w{};  // zeroed once: lanes past count then read finite values
    // Static schedule by hand: one contiguous range of tasks per thread, one dispatch each.
    const std::int64_t threads = omp_get_num_threads(), id = omp_get_thread_num();
    const std::int64_t t0 = tasks * id / threads, t1 = tasks * (id + 1) / threads;
    switch (options.simd) {
      case SimdLevel::kAvx512:
        run_tasks_avx512(work, t0, t1, w);
        break;
      case SimdLevel::kAvx2:
        run_tasks_avx2(work, t0, t1, w);
        break;
      case SimdLevel::kDefault:
        run_tasks_default(work, t0, t1, w);
        break;
    }
  }
}

void fit_rotations(const MatrixX3d& P, const MatrixX3d& Q, const Adjacency& adjacency,
                   const FitRotationsOptions& options, std::vector<Eigen::Matrix3d>* maps,
                   Eigen::VectorXd* residuals) {
  if (P.rows() != Q.rows()) {
    throw InputError("fit_rotations: P has " + std::to_string(P.rows()) + " rows, Q has " +
                     std::to_string(Q.rows()));
  }
  const MatrixX3f Pf = P.cast<float>(), Qf = Q.cast<float>();
  const std::int64_t n = P.rows();
  std::vector<float> m(maps ? 9 * n : 0), r(residuals ? n : 0);
  fit_rotations(ShapeStackView{Pf.data(), 1, n}, ShapeStackView{Qf.data(), 1, n}, {0}, adjacency,
                options, maps ? m.data() : nullptr, residuals ? r.data() : nullptr);
  if (maps) {
    maps->resize(n);
    for (std::int64_t i = 0; i < n; ++i) {
      for (int k = 0; k < 9; ++k) (*maps)[i](k / 3, k % 3) = m[9 * i + k];
    }
  }
  if (residuals) *residuals = Eigen::Map<Eigen::VectorXf>(r.data(), n).cast<double>();
}

void fit_rotations(std::int64_t count, const float* M, float* R) {
  if (count <= 0) return;
  const std::int64_t blocks = (count + kBlock - 1) / kBlock;
#pragma omp parallel
  {
    Block w;
    const float* in[9];
    float *u[9], *v[9];
    const_pointers(w.M, in);
    pointers(w.U, u);
    pointers(w.V, v);
#pragma omp for schedule(static)
    for (std::int64_t t = 0; t < blocks; ++t) {
      const std::int64_t m0 = t * kBlock;
      const int cnt = static_cast<int>(std::min<std::int64_t>(kBlock, count - m0));
      const float* src = M + 9 * m0;
      for (int l = 0; l < cnt; ++l) {
        for (int k = 0; k < 9; ++k) w.M[k][l] = src[9 * l + k];
      }
      svd3x3(cnt, in, u, nullptr, v);
      float* dst = R + 9 * m0;
      for (int l = 0; l < cnt; ++l) {
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) {
            dst[9 * l + 3 * r + c] = w.V[3 * r][l] * w.U[3 * c][l] +
                                     w.V[3 * r + 1][l] * w.U[3 * c + 1][l] +
                                     w.V[3 * r + 2][l] * w.U[3 * c + 2][l];
          }
        }
      }
    }
  }
}

namespace {

Eigen::Matrix3d kabsch(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  const double d = (V * U.transpose()).determinant() < 0 ? -1.0 : 1.0;
  return V * Eigen::Vector3d(1, 1, d).asDiagonal() * U.transpose();
}

}  // namespace

void fit_rotations_reference(const MatrixX3d& P, const MatrixX3d& Q, const Adjacency& adjacency,
                             const FitRotationsOptions& options, std::vector<Eigen::Matrix3d>* maps,
                             Eigen::VectorXd* residuals) {
  check_sizes("P", P.rows(), adjacency);
  check_sizes("Q", Q.rows(), adjacency);
  const Index n = adjacency.num_vertices();
  if (maps) maps->resize(n);
  if (residuals) residuals->resize(n);
  for (Index i = 0; i < n; ++i) {
    Eigen::Matrix3d M = Eigen::Matrix3d::Zero(), C = Eigen::Matrix3d::Zero();
    for (const Index* it = adjacency.begin(i); it != adjacency.end(i); ++it) {
      const Eigen::Vector3d dp = (P.row(i) - P.row(*it)).transpose();
      const Eigen::Vector3d dq = (Q.row(i) - Q.row(*it)).transpose();
      M += dp * dq.transpose();
      C += dp * dp.transpose();
    }
    Eigen::Matrix3d A;
    if (options.mode == FitMode::kAffine) {
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
      const Eigen::Vector3d s = svd.singularValues();
      Eigen::Vector3d inv;
      for (int k = 0; k < 3; ++k) inv(k) = s(k) > options.affine_rcond * s(0) ? 1.0 / s(k) : 0.0;
      A = M.transpose() * svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
    } else {
      A = kabsch(M);
      if (options.mode == FitMode::kSimilarity) {
        const double pp = C.trace();
        A *= pp > 0 ? std::max((A * M).trace(), 0.0) / pp : 0.0;
      }
    }
    if (maps) (*maps)[i] = A;
    if (residuals) {
      double r2 = 0;
      for (const Index* it = adjacency.begin(i); it != adjacency.end(i); ++it) {
        const Eigen::Vector3d dp = (P.row(i) - P.row(*it)).transpose();
        const Eigen::Vector3d dq = (Q.row(i) - Q.row(*it)).transpose();
        r2 += (A * dp - dq).squaredNorm();
      }
      (*residuals)(i) = std::sqrt(r2);
    }
  }
}

std::vector<Eigen::Matrix3d> fit_rotations_reference(const std::vector<Eigen::Matrix3d>& M) {
  std::vector<Eigen::Matrix3d> R(M.size());
  for (std::size_t m = 0; m < M.size(); ++m) R[m] = kabsch(M[m]);
  return R;
}

}  // namespace arapd::geometry
