#include "geometry/fit_rotations.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "geometry/error.h"
#include "geometry/svd3x3.h"

namespace arapd::geometry {
namespace {

// Vertices per task: the structure-of-arrays scratch of one block stays in L1.
constexpr int kBlock = 128;

// Per-thread scratch of one block, structure of arrays (entry k of vertex l at x[k][l]).
struct Block {
  float M[9][kBlock];  // sum dp dq^T
  float C[9][kBlock];  // sum dp dp^T (affine only)
  float pp[kBlock];    // sum |dp|^2
  float U[9][kBlock];  // SVD of M (or of C for affine)
  float S[3][kBlock];
  float V[9][kBlock];
  float A[9][kBlock];  // fitted map
};

template <int N>
void pointers(float (&x)[N][kBlock], float* (&out)[N]) {
  for (int k = 0; k < N; ++k) out[k] = x[k];
}
template <int N>
void const_pointers(float (&x)[N][kBlock], const float* (&out)[N]) {
  for (int k = 0; k < N; ++k) out[k] = x[k];
}

// Fits vertices [v0, v0 + count) of one pair (p, q: n by 3 float arrays).
void fit_block(const float* p, const float* q, const Adjacency& adj, Index v0, int count,
               const FitRotationsOptions& options, Block& w, float* maps, float* residuals) {
  const bool affine = options.mode == FitMode::kAffine;
  // M_i = sum_j (p_i - p_j)(q_i - q_j)^T (eq. Eq:Deformation:i), plus C_i for the affine fit.
  for (int l = 0; l < count; ++l) {
    const Index i = v0 + l;
    const float pi0 = p[3 * i], pi1 = p[3 * i + 1], pi2 = p[3 * i + 2];
    const float qi0 = q[3 * i], qi1 = q[3 * i + 1], qi2 = q[3 * i + 2];
    float m[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    float c[6] = {0, 0, 0, 0, 0, 0};
    for (const Index* it = adj.begin(i); it != adj.end(i); ++it) {
      const Index j = *it;
      const float d0 = pi0 - p[3 * j], d1 = pi1 - p[3 * j + 1], d2 = pi2 - p[3 * j + 2];
      const float e0 = qi0 - q[3 * j], e1 = qi1 - q[3 * j + 1], e2 = qi2 - q[3 * j + 2];
      m[0] += d0 * e0;
      m[1] += d0 * e1;
      m[2] += d0 * e2;
      m[3] += d1 * e0;
      m[4] += d1 * e1;
      m[5] += d1 * e2;
      m[6] += d2 * e0;
      m[7] += d2 * e1;
      m[8] += d2 * e2;
      c[0] += d0 * d0;
      c[1] += d0 * d1;
      c[2] += d0 * d2;
      c[3] += d1 * d1;
      c[4] += d1 * d2;
      c[5] += d2 * d2;
    }
    for (int k = 0; k < 9; ++k) w.M[k][l] = m[k];
    w.pp[l] = c[0] + c[3] + c[5];
    if (affine) {
      w.C[0][l] = c[0];
      w.C[1][l] = w.C[3][l] = c[1];
      w.C[2][l] = w.C[6][l] = c[2];
      w.C[4][l] = c[3];
      w.C[5][l] = w.C[7][l] = c[4];
      w.C[8][l] = c[5];
    }
  }

  const float *in[9], *cin[9];
  float *u[9], *v[9], *s[3];
  const_pointers(w.M, in);
  const_pointers(w.C, cin);
  pointers(w.U, u);
  pointers(w.V, v);
  pointers(w.S, s);
  if (!affine) {
    svd3x3(count, in, u, s, v);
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
    svd3x3(count, cin, u, s, v);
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

  // r_i^2 = sum_j |A dp - dq|^2, evaluated directly: the shortcut |dp|^2 + |dq|^2 - 2 trace(R M)
  // cancels catastrophically in float32 for well-fitting rings (r_i error ~ 3e-4 l_i).
  for (int l = 0; l < count; ++l) {
    const Index i = v0 + l;
    float a[9];
    for (int k = 0; k < 9; ++k) a[k] = w.A[k][l];
    if (maps) {
      float* out = maps + 9 * static_cast<std::int64_t>(i);
      for (int k = 0; k < 9; ++k) out[k] = a[k];
    }
    if (!residuals) continue;
    const float pi0 = p[3 * i], pi1 = p[3 * i + 1], pi2 = p[3 * i + 2];
    const float qi0 = q[3 * i], qi1 = q[3 * i + 1], qi2 = q[3 * i + 2];
    float r2 = 0;
    for (const Index* it = adj.begin(i); it != adj.end(i); ++it) {
      const Index j = *it;
      const float d0 = pi0 - p[3 * j], d1 = pi1 - p[3 * j + 1], d2 = pi2 - p[3 * j + 2];
      const float e0 = a[0] * d0 + a[1] * d1 + a[2] * d2 - (qi0 - q[3 * j]);
      const float e1 = a[3] * d0 + a[4] * d1 + a[5] * d2 - (qi1 - q[3 * j + 1]);
      const float e2 = a[6] * d0 + a[7] * d1 + a[8] * d2 - (qi2 - q[3 * j + 2]);
      r2 += e0 * e0 + e1 * e1 + e2 * e2;
    }
    residuals[i] = std::sqrt(r2);
  }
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
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;
  const std::int64_t blocks = (n + kBlock - 1) / kBlock;
  const std::int64_t tasks = P.num_shapes * blocks;
#pragma omp parallel
  {
    Block w;
#pragma omp for schedule(static)
    for (std::int64_t t = 0; t < tasks; ++t) {
      const std::int64_t b = t / blocks;
      const Index v0 = static_cast<Index>((t % blocks) * kBlock);
      const int count = static_cast<int>(std::min<std::int64_t>(kBlock, n - v0));
      fit_block(P.shape(b), Q.shape(pairs[b]), adjacency, v0, count, options, w,
                maps ? maps + 9 * n * b : nullptr, residuals ? residuals + n * b : nullptr);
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
