#pragma once
// 1-ring vertex adjacency of a triangle mesh in compressed sparse row (CSR) form.

#include <vector>

#include "geometry/core/types.h"

namespace arapd::geometry {

// neighbors[offsets[i] .. offsets[i+1]) are the vertices sharing an edge with vertex i, sorted
// ascending, each once. offsets has num_vertices() + 1 entries. Isolated vertices have an empty
// ring. This is N(i) of the paper (section "Stage III", eq. Eq:Deformation:i).
struct Adjacency {
  std::vector<Index> offsets{0};
  std::vector<Index> neighbors;

  Index num_vertices() const { return static_cast<Index>(offsets.size()) - 1; }
  Index degree(Index i) const { return offsets[i + 1] - offsets[i]; }
  const Index* begin(Index i) const { return neighbors.data() + offsets[i]; }
  const Index* end(Index i) const { return neighbors.data() + offsets[i + 1]; }
  // Number of directed edges (each undirected edge counts twice).
  Index num_directed_edges() const { return static_cast<Index>(neighbors.size()); }
};

// Builds the 1-ring adjacency of the triangles F (#F by 3) over num_vertices vertices.
// Throws InputError when an index of F is outside [0, num_vertices).
Adjacency adjacency(const MatrixX3i& F, Index num_vertices);

}  // namespace arapd::geometry
