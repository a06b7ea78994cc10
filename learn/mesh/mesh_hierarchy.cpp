#include "learn/mesh/mesh_hierarchy.h"

#include <cmath>
#include <string>

#include "geometry/core/error.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/decimate.h"

namespace arapd::learn {

using geometry::Index;

SparseMatrixd chebyshev_laplacian(const geometry::TriMesh& mesh) {
  const Index n = static_cast<Index>(mesh.V.rows());
  const geometry::Adjacency ring = geometry::adjacency(mesh.F, n);
  std::vector<double> inv_sqrt_degree(n, 0.0);
  for (Index i = 0; i < n; ++i)
    if (ring.degree(i) > 0) inv_sqrt_degree[i] = 1.0 / std::sqrt(double(ring.degree(i)));
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(ring.neighbors.size());
  for (Index i = 0; i < n; ++i)
    for (const Index* j = ring.begin(i); j != ring.end(i); ++j)
      entries.emplace_back(i, *j, -inv_sqrt_degree[i] * inv_sqrt_degree[*j]);
  SparseMatrixd laplacian(n, n);
  laplacian.setFromTriplets(entries.begin(), entries.end());
  return laplacian;
}

MeshHierarchy build_mesh_hierarchy(const geometry::TriMesh& mesh, const std::vector<int>& factors) {
  MeshHierarchy hierarchy;
  hierarchy.meshes.push_back(mesh);
  hierarchy.laplacians.push_back(chebyshev_laplacian(mesh));
  for (std::size_t level = 0; level < factors.size(); ++level) {
    const geometry::TriMesh& fine = hierarchy.meshes.back();
    const Index n = static_cast<Index>(fine.V.rows());
    if (factors[level] < 1)
      throw geometry::InputError("mesh hierarchy: pooling factor of level " +
                                 std::to_string(level) + " is " + std::to_string(factors[level]) +
                                 ", expected >= 1");
    const Index target = (n + factors[level] - 1) / factors[level];
    if (target < 4)
      throw geometry::InputError(
          "mesh hierarchy: level " + std::to_string(level + 1) + " would have " +
          std::to_string(target) + " vertices (" + std::to_string(n) + " / " +
          std::to_string(factors[level]) +
          "), expected at least 4; use fewer levels or smaller pooling factors");
    geometry::Decimation decimation = geometry::decimate(fine, target);
    hierarchy.down.push_back(SparseMatrixd(decimation.downsampling_matrix(n)));
    hierarchy.up.push_back(SparseMatrixd(decimation.upsampling_matrix()));
    hierarchy.laplacians.push_back(chebyshev_laplacian(decimation.mesh));
    hierarchy.meshes.push_back(std::move(decimation.mesh));
  }
  return hierarchy;
}

}  // namespace arapd::learn
