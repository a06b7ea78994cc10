#pragma once
// Total area of a triangle mesh.

#include "geometry/core/types.h"

namespace arapd::geometry {

// Sum over the triangles F (#F by 3) of |(v1 - v0) x (v2 - v0)| / 2, with V #V by 3 positions;
// in squared units of V (m^2 for metres). Independent of orientation. Throws InputError when an
// index of F is outside [0, #V).
double surface_area(const MatrixX3d& V, const MatrixX3i& F);

}  // namespace arapd::geometry
