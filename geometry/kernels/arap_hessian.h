#pragma once
// The ARAP Hessian Hbar(p) of the appendix "Details of ARAPReg", as a sparse matrix and as an
// operator applied to blocks of vectors without forming the matrix.
//
// Hbar(p) is the matrix of the quadratic form of arap_energy: e(p, d) = d^T Hbar(p) d for every
// displacement d (stacked vertex-major: entry 3 i + k is coordinate k of vertex i), so the
// Hessian of e in d is 2 Hbar. In the appendix's symbols
//     Hbar = 2 (L (x) I3) - B C^-1 B^T,
// with L the graph Laplacian (L_ii = |N(i)|), C = diag_i( sum_j [e_ij]x^T [e_ij]x ) and B the
// 3n x 3n block matrix with B_ii = sum_j [e_ij]x and B_ji = -[e_ij]x (e_ij = p_i - p_j,
// [e]x the cross-product matrix). The factor 2 on L, which the appendix's expansion drops,
// counts each edge in both 1-rings; without it the form is indefinite (an infinitesimal rotation
// would get energy -d^T (L (x) I3) d). C_i is inverted as a pseudo-inverse: it is singular when
// the ring of i is collinear (one free rotation axis) or empty, and those directions carry no
// energy. Hbar is symmetric positive semi-definite; its null space holds the six rigid motions.

#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "geometry/core/types.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

// Hbar(p) as a 3n x 3n sparse matrix (vertex-major, 3x3 blocks on the 2-ring pattern).
// p: #V by 3 positions; adj: 1-ring of the mesh with adj.num_vertices() == #V.
Eigen::SparseMatrix<double> arap_hessian(const MatrixX3d& p, const Adjacency& adj);

// Applies Hbar(p) to blocks of vectors by gather/scatter over the 1-ring, never forming it:
// precompute once per p (the per-vertex C_i^+), then apply to any number of blocks.
class ArapHessianOperator {
 public:
  ArapHessianOperator(const MatrixX3d& p, const Adjacency& adj);

  // X: 3n x k (vertex-major rows). Returns Hbar X, 3n x k. Multi-threaded over vertices.
  Eigen::MatrixXd apply(const Eigen::MatrixXd& X) const;

  Index num_vertices() const { return adj_.num_vertices(); }

 private:
  Adjacency adj_;
  MatrixX3d p_;
  std::vector<Eigen::Matrix3d> C_pinv_;  // per vertex
};

}  // namespace arapd::geometry
