#pragma once
// The mesh-pooling hierarchy of the Chebyshev autoencoder (ARAPReg / COMA: Ranjan et al. 2018,
// section 3.2; paper section "Stage I" adopts the ARAPReg architecture). Level 0 is the
// template; level l + 1 is level l decimated by quadric collapses (geometry/mesh/decimate.h) to
// ceil(n_l / factor_l) vertices, and the down/up-sampling matrices are COMA's D and U (kept
// vertices; barycentric weights of removed vertices on the coarser surface).
//
// No LibTorch here: the matrices are Eigen sparse (double), converted to tensors by the modules.

#include <string>
#include <vector>

#include <Eigen/SparseCore>

#include "geometry/core/types.h"

namespace arapd::learn {

using SparseMatrixd = Eigen::SparseMatrix<double, Eigen::RowMajor>;

struct MeshHierarchy {
  std::vector<geometry::TriMesh> meshes;  // L + 1 meshes: [0] the template, [L] the coarsest
  std::vector<SparseMatrixd> laplacians;  // L + 1: Chebyshev operator of each level (below)
  std::vector<SparseMatrixd> down;        // L: down[l] is n_{l+1} by n_l (x_{l+1} = down[l] x_l)
  std::vector<SparseMatrixd> up;          // L: up[l] is n_l by n_{l+1} (x_l = up[l] x_{l+1})

  int num_levels() const { return static_cast<int>(down.size()); }
  geometry::Index num_vertices(int level) const {
    return static_cast<geometry::Index>(meshes[level].V.rows());
  }
};

// The rescaled graph Laplacian the Chebyshev recursion runs on (Defferrard et al. 2016,
// eq. 4-5): L~ = 2 L / lambda_max - I with the symmetric normalized Laplacian
// L = I - D^{-1/2} A D^{-1/2} of the 1-ring graph and lambda_max = 2 (the bound COMA and
// torch_geometric's ChebConv use), so L~ = -D^{-1/2} A D^{-1/2}: n by n, symmetric, spectrum in
// [-1, 1]. An isolated vertex gets an empty row.
SparseMatrixd chebyshev_laplacian(const geometry::TriMesh& mesh);

// Builds the hierarchy of `mesh` (a closed or open edge-manifold template) for the pooling
// factors (one per level, each >= 1; factor 1 keeps the level's mesh and identity maps).
// Throws InputError when a level would fall below 4 vertices or decimation fails (the message
// names the level and the vertex counts).
MeshHierarchy build_mesh_hierarchy(const geometry::TriMesh& mesh, const std::vector<int>& factors);

// The hierarchy a template allows: levels are added as build_mesh_hierarchy adds them until one
// cannot be built (it would fall below 4 vertices, or decimation finds no legal collapse, as on
// small templates with boundaries); the levels before it are kept and `stopped` says why ("" when
// every factor was used). Throws InputError when not even the first level can be built, naming
// autoencoder.pooling and the vertex counts.
struct AdaptedHierarchy {
  MeshHierarchy hierarchy;
  std::string stopped;
};
AdaptedHierarchy build_mesh_hierarchy_adapted(const geometry::TriMesh& mesh,
                                              const std::vector<int>& factors);

}  // namespace arapd::learn
