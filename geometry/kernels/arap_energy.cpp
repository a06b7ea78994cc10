#include "geometry/kernels/arap_energy.h"

#include <string>

#include <Eigen/Dense>

#include "geometry/core/error.h"

namespace arapd::geometry {

double arap_energy(const MatrixX3d& p, const MatrixX3d& d, const Adjacency& adj) {
  if (p.rows() != adj.num_vertices() || d.rows() != p.rows()) {
    throw InputError("arap_energy: p is " + std::to_string(p.rows()) + "x3 and d is " +
                     std::to_string(d.rows()) + "x3, expected both " +
                     std::to_string(adj.num_vertices()) + "x3 (the adjacency's vertex count)");
  }
  double e = 0;
#pragma omp parallel for reduction(+ : e) schedule(static)
  for (Index i = 0; i < adj.num_vertices(); ++i) {
    const Index deg = adj.degree(i);
    if (deg == 0) continue;
    // c x e_ij = -[e_ij]_x c, so row block j of A is -[e_ij]_x and of b is d_i - d_j.
    Eigen::MatrixXd A(3 * deg, 3);
    Eigen::VectorXd b(3 * deg);
    Index r = 0;
    for (const Index* j = adj.begin(i); j != adj.end(i); ++j, r += 3) {
      const Eigen::Vector3d eij = (p.row(i) - p.row(*j)).transpose();
      Eigen::Matrix3d cross;
      cross << 0, -eij.z(), eij.y(), eij.z(), 0, -eij.x(), -eij.y(), eij.x(), 0;
      A.block<3, 3>(r, 0) = -cross;
      b.segment<3>(r) = (d.row(i) - d.row(*j)).transpose();
    }
    const Eigen::Vector3d c = A.completeOrthogonalDecomposition().solve(b);
    e += (A * c - b).squaredNorm();
  }
  return e;
}

}  // namespace arapd::geometry
