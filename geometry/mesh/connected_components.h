#pragma once
// Connected components of a triangle mesh.

#include <vector>

#include "geometry/core/types.h"

namespace arapd::geometry {

// What joins two triangles into one component.
enum class Connectivity {
  kSharedVertex,  // triangles sharing at least one vertex (the usual definition; a pinch vertex
                  // joins the surfaces it touches)
  kSharedEdge,    // triangles sharing an undirected edge (surfaces touching at a vertex stay apart)
};

struct ConnectedComponents {
  // Number of components (0 for a mesh without triangles).
  Index count = 0;
  // #F entries: component of each triangle. Components are numbered in order of their first
  // triangle, so triangle 0 is in component 0.
  std::vector<Index> face_component;
  // num_vertices entries: component of each vertex, -1 for vertices no triangle references. With
  // kSharedEdge a pinch vertex lies in several components; it gets the one of its first triangle.
  std::vector<Index> vertex_component;
};

// Components of the triangles F (#F by 3 indices into num_vertices vertices).
// Throws InputError when an index of F is outside [0, num_vertices).
ConnectedComponents connected_components(const MatrixX3i& F, Index num_vertices,
                                         Connectivity connectivity = Connectivity::kSharedVertex);

}  // namespace arapd::geometry
