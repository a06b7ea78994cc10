#pragma once
// Importing a folder of registered meshes (the DFAUST/COMA habit: one OBJ/PLY/OFF file per
// shape, all with the same vertex order and faces) as a mesh ShapeCollection.

#include <string>

#include "geometry/collection/shape_collection.h"
#include "geometry/io/import_options.h"

namespace arapd::geometry {

// Reads every .obj, .ply and .off file directly in dir (any case; other files, sub-folders
// and names starting with '.' are ignored), sorted by file name (byte-wise: zero-pad numbers),
// one shape per file. The first file is the template (its faces and positions become
// template_mesh); every other file must have the same vertex count, face count and faces in the
// same order. manifest.shape_names holds the file names. Throws InputError for an empty folder,
// an unreadable file (read_mesh's errors: empty, truncated, NaN coordinates, ...) or the FIRST
// file whose connectivity differs, saying how ("'b.obj' has 502 vertices, expected 500 as in
// 'a.obj'", "... face 17 is (3, 4, 9), expected (3, 4, 8) as in 'a.obj'").
ShapeCollection import_mesh_folder(const std::string& dir, const ImportOptions& options = {});

}  // namespace arapd::geometry
