#pragma once
// Boundary edges of a triangle mesh: edges used by exactly one triangle.

#include "geometry/core/types.h"

namespace arapd::geometry {

// Returns #B by 2 boundary edges, oriented as in their one face (so they run counter-clockwise
// around holes seen from outside), sorted by (first, second). Empty for a closed mesh.
MatrixX2i boundary_edges(const MatrixX3i& F);

}  // namespace arapd::geometry
