#pragma once
// Euler characteristic chi = V - E + F of a triangle mesh.

#include "geometry/core/types.h"

namespace arapd::geometry {

// chi = V - E + F of the triangles F (#F by 3), where V counts only the vertices F references
// (isolated rows of a vertex matrix do not change the surface), E the distinct undirected edges
// and F the triangles. A closed orientable surface of genus g has chi = 2 - 2g per component, so
// a single sphere-like surface has chi = 2: the test of the paper's Stage III ("Implicit
// generative model": V - E + F = 2). Degenerate triangles (a repeated index) count as faces but
// add no self-edge. Throws InputError on a negative index.
Index euler_characteristic(const MatrixX3i& F);

// Same, but V = num_vertices counts every vertex, isolated ones included (each adds 1, the
// Euler characteristic of a point). Throws InputError when an index is outside [0, num_vertices).
Index euler_characteristic(const MatrixX3i& F, Index num_vertices);

}  // namespace arapd::geometry
