#include "geometry/mesh/adjacency.h"

#include <algorithm>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {

Adjacency adjacency(const MatrixX3i& F, Index num_vertices) {
  if (num_vertices < 0) throw InputError("adjacency: num_vertices must be >= 0");
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index v = F(f, c);
      if (v < 0 || v >= num_vertices) {
        throw InputError("adjacency: face " + std::to_string(f) + " corner " + std::to_string(c) +
                         " has vertex index " + std::to_string(v) + ", expected [0, " +
                         std::to_string(num_vertices) + ")");
      }
    }
  }
  // Count directed half-edges per vertex (an upper bound of the degree), fill, then sort and
  // deduplicate each ring in place and compact.
  std::vector<Index> count(num_vertices + 1, 0);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) count[F(f, c) + 1] += 2;
  }
  for (Index i = 0; i < num_vertices; ++i) count[i + 1] += count[i];
  std::vector<Index> raw(count.back());
  std::vector<Index> fill(count.begin(), count.end() - 1);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index a = F(f, c), b = F(f, (c + 1) % 3), d = F(f, (c + 2) % 3);
      raw[fill[a]++] = b;
      raw[fill[a]++] = d;
    }
  }
  Adjacency adj;
  adj.offsets.assign(num_vertices + 1, 0);
  adj.neighbors.reserve(raw.size() / 2);
  for (Index i = 0; i < num_vertices; ++i) {
    auto first = raw.begin() + count[i], last = raw.begin() + count[i + 1];
    std::sort(first, last);
    last = std::unique(first, last);
    for (auto it = first; it != last; ++it) {
      if (*it != i) adj.neighbors.push_back(*it);  // a degenerate face may repeat i itself
    }
    adj.offsets[i + 1] = static_cast<Index>(adj.neighbors.size());
  }
  return adj;
}

}  // namespace arapd::geometry
