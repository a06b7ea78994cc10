#pragma once
// The small-deformation ARAP energy e(p, d) of the appendix "Details of ARAPReg".

#include "geometry/core/types.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::geometry {

// e(p, d) = sum_i min_{c_i} sum_{j in N(i)} || c_i x (p_i - p_j) - (d_i - d_j) ||^2
//
// p: #V by 3 rest positions; d: #V by 3 displacement (same units); adj: 1-ring of the mesh.
// Units: squared length. Zero exactly when d is an infinitesimal rigid motion (d_i = t + w x p_i).
// Each inner minimum is solved as its own least-squares problem (minimum-norm solution when the
// ring is degenerate), independently of arap_hessian, so the two check each other.
double arap_energy(const MatrixX3d& p, const MatrixX3d& d, const Adjacency& adj);

}  // namespace arapd::geometry
