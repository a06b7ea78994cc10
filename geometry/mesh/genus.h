#pragma once
// Genus of each connected component of a closed oriented triangle mesh.

#include <vector>

#include "geometry/core/types.h"

namespace arapd::geometry {

// One entry per connected component (by shared vertices, numbered as connected_components does):
// g = (2 - chi) / 2 with chi = V - E + F of that component (Euler-Poincare formula; sphere 0,
// torus 1), or -1 where the component is not a closed, consistently oriented 2-manifold (it has a
// boundary, a non-manifold edge or vertex, a misoriented edge or a degenerate triangle), for which
// that formula does not give a genus. See surface_topology for the reason.
// Throws InputError on a negative index.
std::vector<Index> genus(const MatrixX3i& F);

}  // namespace arapd::geometry
