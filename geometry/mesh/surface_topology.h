#pragma once
// Per-component topology of a triangle mesh: counts, defects and genus. The shared engine of
// genus() and genus0_check(), and a validation report in its own right.

#include <vector>

#include "geometry/core/types.h"
#include "geometry/mesh/connected_components.h"

namespace arapd::geometry {

// Topology of one connected component (by shared vertices).
struct ComponentTopology {
  Index num_vertices = 0;               // vertices referenced by the component's triangles
  Index num_edges = 0;                  // distinct undirected edges
  Index num_faces = 0;                  // triangles
  Index num_degenerate_faces = 0;       // triangles repeating a vertex index
  Index num_boundary_edges = 0;         // edges in exactly one triangle
  Index num_non_manifold_edges = 0;     // edges in three or more triangles
  Index num_misoriented_edges = 0;      // edges in two triangles that run it the same way
  Index num_non_manifold_vertices = 0;  // vertices whose triangles do not form one fan

  Index euler_characteristic() const { return num_vertices - num_edges + num_faces; }
  // A closed, consistently oriented 2-manifold: no degenerate face, every edge in exactly two
  // triangles with opposite directions, every vertex a single fan.
  bool is_closed_oriented_manifold() const {
    return num_degenerate_faces == 0 && num_boundary_edges == 0 && num_non_manifold_edges == 0 &&
           num_misoriented_edges == 0 && num_non_manifold_vertices == 0;
  }
  // g = (2 - chi) / 2 for a closed oriented manifold (Euler-Poincare formula), else -1.
  Index genus() const {
    const Index chi = euler_characteristic();
    return is_closed_oriented_manifold() && chi % 2 == 0 ? (2 - chi) / 2 : -1;
  }
};

struct SurfaceTopology {
  ConnectedComponents components;                // by shared vertices, over max(F) + 1 vertices
  std::vector<ComponentTopology> per_component;  // components.count entries
};

// Topology of the triangles F (#F by 3, counter-clockwise seen from outside). Only referenced
// vertices count. Throws InputError on a negative index.
SurfaceTopology surface_topology(const MatrixX3i& F);

}  // namespace arapd::geometry
