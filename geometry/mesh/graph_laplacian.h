#pragma once
// Combinatorial graph Laplacian of a mesh's 1-ring graph.

#include <Eigen/SparseCore>

#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

// L (n by n) with L_ii = |N(i)|, L_ij = -1 for j in N(i), 0 otherwise: the L of the appendix
// "Details of ARAPReg". Symmetric positive semi-definite; L * ones = 0.
Eigen::SparseMatrix<double> graph_laplacian(const Adjacency& adj);

}  // namespace arapd::geometry
