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

namespace {

// Appends the level that pools the last mesh of `hierarchy` by `factor`; throws InputError
// naming the level when it cannot be built.
void add_level(MeshHierarchy& hierarchy, int factor) {
  const int level = hierarchy.num_levels();
  const geometry::TriMesh& fine = hierarchy.meshes.back();
  const Index n = static_cast<Index>(fine.V.rows());
  if (factor < 1)
    throw geometry::InputError("mesh hierarchy: pooling factor of level " + std::to_string(level) +
                               " is " + std::to_string(factor) + ", expected >= 1");
  const Index target = (n + factor - 1) / factor;
  if (target < 4)
    throw geometry::InputError("mesh hierarchy: level " + std::to_string(level + 1) +
                               " would have " + std::to_string(target) + " vertices (" +
                               std::to_string(n) + " / " + std::to_string(factor) +
                               "), expected at least 4; use fewer levels or smaller pooling "
                               "factors");
  geometry::Decimation decimation = geometry::decimate(fine, target);
  hierarchy.down.push_back(SparseMatrixd(decimation.downsampling_matrix(n)));
  hierarchy.up.push_back(SparseMatrixd(decimation.upsampling_matrix()));
  hierarchy.laplacians.push_back(chebyshev_laplacian(decimation.mesh));
  hierarchy.meshes.push_back(std::move(decimation.mesh));
}

MeshHierarchy first_level(const geometry::TriMesh& mesh) {
  MeshHierarchy hierarchy;
  hierarchy.meshes.push_back(mesh);
  hierarchy.laplacians.push_back(chebyshev_laplacian(mesh));
  return hierarchy;
}

}  // namespace

MeshHierarchy build_mesh_hierarchy(const geometry::TriMesh& mesh, const std::vector<int>& factors) {
  MeshHierarchy hierarchy = first_level(mesh);
  for (const int factor : factors) add_level(hierarchy, factor);
  return hierarchy;
}

AdaptedHierarchy build_mesh_hierarchy_adapted(const geometry::TriMesh& mesh,
                                              const std::vector<int>& factors) {
  AdaptedHierarchy r{first_level(mesh), ""};
  for (std::size_t level = 0; level < factors.size(); ++level) {
    try {
      add_level(r.hierarchy, factors[level]);
    } catch (const geometry::InputError& e) {
      if (factors[level] < 1) throw;  // a bad setting, not a limit of the template
      const std::string why = e.what();
      if (level == 0) {
        // A value that works, found by trying it: halving once, else no pooling at all.
        bool halving_works = false;
        if (factors[0] > 2) {
          try {
            MeshHierarchy trial = first_level(mesh);
            add_level(trial, 2);
            halving_works = true;
          } catch (const geometry::InputError&) {
          }
        }
        throw geometry::InputError(
            "autoencoder.pooling: the template (" + std::to_string(mesh.V.rows()) +
            " vertices) cannot be pooled by " + std::to_string(factors[0]) + " even once (" + why +
            "); use " +
            (halving_works ? std::string("autoencoder.pooling = [2] (with one channels entry)")
                           : std::string("autoencoder.pooling = [1] or architecture = \"mlp\"")));
      }
      r.stopped = "the template of " + std::to_string(mesh.V.rows()) + " vertices allows " +
                  std::to_string(level) + " of the " + std::to_string(factors.size()) +
                  " pooling levels (level " + std::to_string(level + 1) + " stops at: " + why + ")";
      break;
    }
  }
  return r;
}

}  // namespace arapd::learn
