#include "geometry/mesh/graph_laplacian.h"

#include <vector>

namespace arapd::geometry {

Eigen::SparseMatrix<double> graph_laplacian(const Adjacency& adj) {
  const Index n = adj.num_vertices();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(adj.neighbors.size() + n);
  for (Index i = 0; i < n; ++i) {
    t.emplace_back(i, i, static_cast<double>(adj.degree(i)));
    for (const Index* j = adj.begin(i); j != adj.end(i); ++j) t.emplace_back(i, *j, -1.0);
  }
  Eigen::SparseMatrix<double> L(n, n);
  L.setFromTriplets(t.begin(), t.end());
  return L;
}

}  // namespace arapd::geometry
