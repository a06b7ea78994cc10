#pragma once
// Reading point sets (with optional normals) from PLY and XYZ files.

#include <string>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Reads the points of a .ply file (through OpenMesh; faces, if any, are ignored; normals are
// read when the file has nx ny nz) or of a .xyz file (ASCII, one point per line: "x y z" or
// "x y z nx ny nz"; blank lines and lines starting with '#' are skipped; every line must have
// the same number of columns). Throws InputError naming the file and line for a missing, empty
// or malformed file and for NaN/Inf values.
PointSet read_point_set(const std::string& path);

}  // namespace arapd::geometry
