#pragma once
// GenCorres' local parameterization of an implicit surface (paper section "GenCorres",
// eq. Eq:Implicit:Constraint and Eq:Mesh:Parameterization; appendix "Details of GenCorres"):
// given a mesh p of the level set {g(., z) = 0} and the decoder's spatial gradients
// a_i = dg/dx(p_i, z) at its vertices, the displacement of least ARAP energy that carries the
// mesh onto the neighbouring level set {g(., z + eps v) = 0} to first order,
//     d = argmin_d d^T Hbar(p) d   s.t.   a_i . d_i = f_i   for every vertex i,
// with f_i = -dg/dz(p_i, z) . v (eq. Eq:Imp:Linear:Cons). Hbar is geometry/kernels/arap_hessian.h's
// (rigid motions in its null space; the constraints pin them down on any surface that is not
// invariant under a rigid motion).
//
// The KKT system of the paper, K [d; lambda] = [0; f] with K = [Hbar C^T; C 0] and C the n x 3n
// matrix of the rows a_i^T, is solved by eliminating the constraints (the null-space method):
// each constraint involves only its own vertex, so d_i = f_i a_i / |a_i|^2 + T_i t_i with T_i an
// orthonormal 3 x 2 basis of the tangent plane a_i^perp, and the 2n tangential unknowns solve
// the symmetric positive definite system (T^T Hbar T + eps I) t = -T^T Hbar d_0 by a sparse
// Cholesky factorization (Eigen's SimplicialLLT, AMD ordering). eps = 1e-10 of the mean diagonal
// keeps it definite for shapes with a rigid symmetry (a sphere's rotations move no vertex off
// it); it changes d by ~1e-10 relative elsewhere. The multipliers follow from the first block
// row, lambda_i = a_i . (r - Hbar d)_i / |a_i|^2.
//
// The same factorization solves K [w; mu] = [r; f] for any r, in particular the adjoint system
// K [w; mu] = [dL/dd; 0] that backpropagates a loss through the solve (implicit
// differentiation; learn/implicit/implicit_regularizer.h).

#include <string>

#include <Eigen/Core>
#include <Eigen/SparseCholesky>

#include "geometry/core/types.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

class LevelSetDisplacement {
 public:
  // p: the mesh's vertices (#V by 3), adj its 1-ring, a the gradients (#V by 3). Factorizes once;
  // never throws on a degenerate surface: ok() is false and problem() says why (a vanishing
  // gradient at a vertex, a failed factorization). Throws InputError on mismatched sizes or
  // non-finite input.
  LevelSetDisplacement(const MatrixX3d& p, const Adjacency& adj, const MatrixX3d& a);

  bool ok() const { return problem_.empty(); }
  const std::string& problem() const { return problem_; }
  Index num_vertices() const { return static_cast<Index>(a_.rows()); }
  // Hbar(p), 3n x 3n (the objective's matrix).
  const Eigen::SparseMatrix<double>& hessian() const { return H_; }

  struct Solution {
    Eigen::MatrixXd d;       // 3n x k, vertex-major rows (row 3 i + c: coordinate c of vertex i)
    Eigen::MatrixXd lambda;  // n x k, the constraints' multipliers
  };
  // Solves K [d; lambda] = [r; f] column by column: r is 3n x k (or empty: zero), f is n x k
  // (or empty: zero); at least one is given. Requires ok().
  Solution solve(const Eigen::MatrixXd& r, const Eigen::MatrixXd& f) const;
  // The parameterization's displacements d(z, v) for right-hand sides f (n x k).
  Solution displacements(const Eigen::MatrixXd& f) const { return solve({}, f); }

 private:
  MatrixX3d a_;                    // the gradients
  Eigen::VectorXd inverse_norm2_;  // 1 / |a_i|^2
  Eigen::SparseMatrix<double> H_;  // Hbar(p)
  Eigen::SparseMatrix<double> T_;  // 3n x 2n, block diagonal: the tangent bases T_i
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> reduced_;  // T^T Hbar T + eps I
  std::string problem_;
};

}  // namespace arapd::geometry
