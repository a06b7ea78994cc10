#pragma once
// Reading triangle meshes from OBJ, PLY (ASCII or binary) and OFF files through OpenMesh.

#include <string>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Reads the mesh at path; the format comes from the extension (.obj, .ply, .off, any case).
// Vertex order is the file's order, so meshes of one registered collection keep their
// correspondence. Polygons are fan-triangulated. Throws InputError naming the file when it is
// missing, empty, truncated (OFF/PLY element counts), unreadable, has no vertices, has faces
// OpenMesh had to drop or split (out-of-range or repeated indices, non-manifold edges or
// vertices), or holds NaN/Inf coordinates. Units are whatever the file uses.
TriMesh read_mesh(const std::string& path);

}  // namespace arapd::geometry
