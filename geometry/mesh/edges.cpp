#include "geometry/mesh/edges.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace arapd::geometry {

MatrixX2i edges(const MatrixX3i& F) {
  std::vector<std::pair<Index, Index>> e;
  e.reserve(3 * F.rows());
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      Index a = F(f, c), b = F(f, (c + 1) % 3);
      if (a == b) continue;
      if (a > b) std::swap(a, b);
      e.emplace_back(a, b);
    }
  }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  MatrixX2i E(static_cast<Eigen::Index>(e.size()), 2);
  for (std::size_t k = 0; k < e.size(); ++k) {
    E(k, 0) = e[k].first;
    E(k, 1) = e[k].second;
  }
  return E;
}

}  // namespace arapd::geometry
