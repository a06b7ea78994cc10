#pragma once
// Edges of a triangle mesh that are not shared by exactly two triangles (for validation).

#include <vector>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct NonManifoldEdges {
  // #N by 2 undirected edges (i, j), i < j, sorted lexicographically, whose number of triangles
  // is not 2: boundary edges (1) and fins (3 or more). Empty exactly when every edge of the mesh
  // is shared by two triangles, as on a closed edge-manifold surface.
  MatrixX2i edges;
  // #N entries: the number of triangles using each of those edges.
  std::vector<Index> face_count;
};

// Checks the triangles F (#F by 3). Degenerate corners (a face repeating a vertex) add no
// self-edge; a face that uses an edge twice counts twice. Does not look at orientation
// (surface_topology counts misoriented edges). Throws InputError on a negative index.
NonManifoldEdges non_manifold_edges(const MatrixX3i& F);

}  // namespace arapd::geometry
