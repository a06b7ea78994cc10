#pragma once
// Unique undirected edges of a triangle mesh.

#include "geometry/core/types.h"

namespace arapd::geometry {

// Returns #E by 2 edges (i, j) with i < j, sorted lexicographically, each undirected edge of the
// triangles F once. Degenerate corners (a face repeating a vertex) contribute no self-edge.
MatrixX2i edges(const MatrixX3i& F);

}  // namespace arapd::geometry
