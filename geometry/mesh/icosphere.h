#pragma once
// Geodesic icosphere: a closed genus-0 test and benchmark mesh with near-uniform triangles.

#include "geometry/core/types.h"

namespace arapd::geometry {

// Unit-radius sphere mesh centred at the origin: each icosahedron face is split into
// frequency^2 triangles and projected to the sphere, giving 10 f^2 + 2 vertices and 20 f^2
// faces, outward oriented. frequency must be >= 1 (f = 26 gives 6762 vertices, SMPL scale).
TriMesh icosphere(int frequency);

}  // namespace arapd::geometry
