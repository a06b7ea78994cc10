#include "geometry/mesh/non_manifold_edges.h"

#include <algorithm>
#include <array>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {

NonManifoldEdges non_manifold_edges(const MatrixX3i& F) {
  if (F.size() > 0 && F.minCoeff() < 0) {
    throw InputError("non_manifold_edges: F holds a negative index (" +
                     std::to_string(F.minCoeff()) + "); expected indices >= 0");
  }
  std::vector<std::array<Index, 2>> e;
  e.reserve(3 * static_cast<std::size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index a = F(f, c), b = F(f, (c + 1) % 3);
      if (a != b) e.push_back({std::min(a, b), std::max(a, b)});
    }
  }
  std::sort(e.begin(), e.end());
  std::vector<std::array<Index, 2>> bad;
  NonManifoldEdges out;
  for (std::size_t k = 0; k < e.size();) {
    std::size_t m = k + 1;
    while (m < e.size() && e[m] == e[k]) ++m;
    if (m - k != 2) {
      bad.push_back(e[k]);
      out.face_count.push_back(static_cast<Index>(m - k));
    }
    k = m;
  }
  out.edges.resize(static_cast<Eigen::Index>(bad.size()), 2);
  for (std::size_t k = 0; k < bad.size(); ++k) out.edges.row(k) << bad[k][0], bad[k][1];
  return out;
}

}  // namespace arapd::geometry
