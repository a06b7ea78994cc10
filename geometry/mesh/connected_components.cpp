#include "geometry/mesh/connected_components.h"

#include <algorithm>
#include <array>
#include <numeric>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// Union-find over triangles with path halving; the root of a set is its smallest triangle, which
// makes the numbering below independent of the order of unions.
struct DisjointSets {
  std::vector<Index> parent;
  explicit DisjointSets(Index n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  Index find(Index x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(Index a, Index b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent[a] = b;
  }
};

}  // namespace

ConnectedComponents connected_components(const MatrixX3i& F, Index num_vertices,
                                         Connectivity connectivity) {
  const Index nf = static_cast<Index>(F.rows());
  for (Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      if (F(f, c) < 0 || F(f, c) >= num_vertices) {
        throw InputError("connected_components: F(" + std::to_string(f) + ", " + std::to_string(c) +
                         ") = " + std::to_string(F(f, c)) + " is outside [0, " +
                         std::to_string(num_vertices) + ")");
      }
    }
  }
  DisjointSets sets(nf);
  if (connectivity == Connectivity::kSharedVertex) {
    std::vector<Index> first_face(num_vertices, -1);
    for (Index f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) {
        Index& first = first_face[F(f, c)];
        if (first < 0) {
          first = f;
        } else {
          sets.unite(first, f);
        }
      }
    }
  } else {
    std::vector<std::array<Index, 3>> half;  // (min vertex, max vertex, face)
    half.reserve(3 * static_cast<std::size_t>(nf));
    for (Index f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) {
        const Index a = F(f, c), b = F(f, (c + 1) % 3);
        if (a != b) half.push_back({std::min(a, b), std::max(a, b), f});
      }
    }
    std::sort(half.begin(), half.end());
    for (std::size_t k = 1; k < half.size(); ++k) {
      if (half[k][0] == half[k - 1][0] && half[k][1] == half[k - 1][1]) {
        sets.unite(half[k][2], half[k - 1][2]);
      }
    }
  }
  ConnectedComponents out;
  out.face_component.assign(nf, -1);
  out.vertex_component.assign(num_vertices, -1);
  std::vector<Index> id_of_root(nf, -1);
  for (Index f = 0; f < nf; ++f) {
    Index& id = id_of_root[sets.find(f)];
    if (id < 0) id = out.count++;
    out.face_component[f] = id;
    for (int c = 0; c < 3; ++c) {
      if (out.vertex_component[F(f, c)] < 0) out.vertex_component[F(f, c)] = id;
    }
  }
  return out;
}

}  // namespace arapd::geometry
