#pragma once
// Writing point sets (with optional normals) to PLY and XYZ files.

#include <string>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Writes points (and normals when points.N is non-empty) to a .ply (ASCII, through OpenMesh) or
// .xyz file, through a temporary name and a rename. Throws InputError for NaN/Inf values or a
// normal matrix whose row count differs from the points'.
void write_point_set(const std::string& path, const PointSet& points, int precision = 9);

}  // namespace arapd::geometry
