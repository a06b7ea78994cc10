#pragma once
// Signed volume enclosed by a closed triangle mesh.

#include "geometry/core/types.h"

namespace arapd::geometry {

// Signed volume of the closed triangle mesh (V #V by 3 positions, F #F by 3 indices), in cubed
// units of V (m^3 for metres), by the divergence theorem: the sum over triangles of
// det(v0 - c, v1 - c, v2 - c) / 6, the signed volumes of the tetrahedra joining each triangle to
// a point c. Positive when the triangles are counter-clockwise seen from outside (normals
// (v1 - v0) x (v2 - v0) pointing outward, the convention of this library), negative when
// inverted. For a closed mesh the result does not depend on c; this uses c = the mean of the rows
// of V, which keeps the terms small for a mesh far from the origin. For an open mesh the result
// is the signed volume of the cone from that c, not a meaningful enclosed volume.
// Throws InputError when an index of F is outside [0, #V).
double enclosed_volume(const MatrixX3d& V, const MatrixX3i& F);

}  // namespace arapd::geometry
