#include "geometry/mesh/boundary_edges.h"

#include <algorithm>
#include <array>
#include <vector>

namespace arapd::geometry {

MatrixX2i boundary_edges(const MatrixX3i& F) {
  // Key each directed half-edge by its undirected pair; an undirected edge seen once is boundary.
  std::vector<std::array<Index, 4>> half;  // (min, max, from, to)
  half.reserve(3 * F.rows());
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index a = F(f, c), b = F(f, (c + 1) % 3);
      if (a == b) continue;
      half.push_back({std::min(a, b), std::max(a, b), a, b});
    }
  }
  std::sort(half.begin(), half.end());
  std::vector<std::array<Index, 2>> out;
  for (std::size_t k = 0; k < half.size();) {
    std::size_t m = k + 1;
    while (m < half.size() && half[m][0] == half[k][0] && half[m][1] == half[k][1]) ++m;
    if (m - k == 1) out.push_back({half[k][2], half[k][3]});
    k = m;
  }
  std::sort(out.begin(), out.end());
  MatrixX2i B(static_cast<Eigen::Index>(out.size()), 2);
  for (std::size_t k = 0; k < out.size(); ++k) B.row(k) << out[k][0], out[k][1];
  return B;
}

}  // namespace arapd::geometry
