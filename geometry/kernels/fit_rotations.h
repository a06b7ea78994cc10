#pragma once
// Per-vertex best-fit rotations (or similarities, or affine maps) between shapes of one
// connectivity, with the fitting residual r_i of the paper, batched over many (P, Q) pairs.
//
// Paper, section "Stage III", eq. Eq:Deformation:i: for vertex i with 1-ring N(i),
//   r_i(p, q) = ( min_R sum_{j in N(i)} || R (p_i - p_j) - (q_i - q_j) ||^2 )^(1/2),
// solved by Arun et al. 1987 from the SVD of M_i = sum_j (p_i - p_j)(q_i - q_j)^T =
// U diag(sigma) V^T: R_i = V U^T with U, V proper rotations and sigma_2 signed (so det R = +1
// without a separate reflection fix; equal to the paper's V diag(1, 1, sign det M) U^T).
// Appendix variants: similarity s R (s* = trace(R M) / sum |dp|^2 >= 0) and affine
// A = M^T C^+ with C = sum_j dp dp^T (pseudo-inverse for rank-deficient rings).
//
// Conventions: maps act on column vectors and take P's edge vectors to Q's:
// map_i (p_i - p_j) ~ (q_i - q_j). A map is stored as 9 floats, row-major.
//
// Degenerate rings: an isolated vertex gets the identity map and r_i = 0. A single neighbour
// (or collinear edges) leaves the rotation free about the edge direction; some valid proper
// rotation is returned (det +1) and the residual is still the exact minimum, e.g. for one edge
// r_i = | |q_i - q_j| - |p_i - p_j| | under kRigid (0 under kSimilarity with s = |dq| / |dp|).
//
// Accuracy of the float32 path against fit_rotations_reference (double, Eigen::JacobiSVD), with
// l_i = (sum_j |dp|^2 + |dq|^2)^(1/2) the ring's scale: |r_i - r_i_ref| <= 1e-5 l_i and
// max |R_i - R_i_ref| <= 1e-4 for rigid rings whose singular values are separated
// (sigma_1 - |sigma_2| >= 1e-2 sigma_0); the residual bound holds for every ring under kRigid
// and kSimilarity, and under kAffine for well-conditioned C (icosphere rings); an ill-conditioned
// C (e.g. three random edges) can exceed it a few times (3e-5 l_i seen). Every SimdLevel gives
// these bounds.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"
#include "geometry/kernels/svd3x3.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

// Which per-vertex map is fitted (paper appendix "similarity / affine variants").
enum class FitMode {
  kRigid,       // proper rotation R (det +1)
  kSimilarity,  // s R with the optimal scale s >= 0
  kAffine,      // general 3x3 A by least squares
};

struct FitRotationsOptions {
  FitMode mode = FitMode::kRigid;  // map family of eq. Eq:Deformation:i
  // kAffine only: singular values of C = sum dp dp^T below affine_rcond * sigma_max(C) count as
  // zero in the pseudo-inverse (flat or collinear rings). Relative, dimensionless.
  double affine_rcond = 1e-5;
  // Instruction set of the batched float32 path (default: best_simd_level(), which ARAPD_ISA
  // caps); a level above hardware_simd_level() is rejected.
  // Tests force each level; all give the accuracy stated above.
  SimdLevel simd = best_simd_level();
};

// Batched fits: pair b compares P shape b with Q shape pairs[b], for b in [0, P.num_shapes).
//   P          B shapes of n points (float32, (B, n, 3) row-major), any length unit
//   Q          T shapes of n points, e.g. the resident training set
//   pairs      B indices into Q, each in [0, T)
//   adjacency  1-ring of the shared connectivity, n vertices
//   maps       null, or B * n * 9 floats: map of vertex i of pair b at (b * n + i) * 9, row-major
//   residuals  null, or B * n floats: r_i of pair b at b * n + i, in P's length unit
// Runs on all OpenMP threads over (pair, block of vertices). Throws InputError on mismatched
// sizes or out-of-range pairs.
void fit_rotations(const ShapeStackView& P, const ShapeStackView& Q,
                   const std::vector<Index>& pairs, const Adjacency& adjacency,
                   const FitRotationsOptions& options, float* maps, float* residuals);

// One pair in double-precision containers (computed by the float32 path above; for double
// accuracy use fit_rotations_reference). P, Q: n by 3. maps (resized to n) and residuals
// (resized to n) may be null.
void fit_rotations(const MatrixX3d& P, const MatrixX3d& Q, const Adjacency& adjacency,
                   const FitRotationsOptions& options, std::vector<Eigen::Matrix3d>* maps,
                   Eigen::VectorXd* residuals);

// Bare rotation fits: R_m = argmax_{R in SO(3)} trace(R M_m) for count 3x3 matrices M
// (count * 9 floats, row-major, e.g. covariances sum dp dq^T); writes count * 9 floats to R.
void fit_rotations(std::int64_t count, const float* M, float* R);

// Double-precision reference of the per-vertex fit (Eigen::JacobiSVD), same conventions.
void fit_rotations_reference(const MatrixX3d& P, const MatrixX3d& Q, const Adjacency& adjacency,
                             const FitRotationsOptions& options, std::vector<Eigen::Matrix3d>* maps,
                             Eigen::VectorXd* residuals);

// Double-precision reference of the bare fits: V diag(1, 1, sign det(V U^T)) U^T for M = U S V^T.
std::vector<Eigen::Matrix3d> fit_rotations_reference(const std::vector<Eigen::Matrix3d>& M);

}  // namespace arapd::geometry
