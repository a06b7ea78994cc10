#pragma once
// Importing an (S, n, 3) .npy stack of vertex positions plus a template mesh giving the shared
// connectivity (the Neural3DMM habit) as a mesh ShapeCollection.

#include <string>

#include "geometry/collection/shape_collection.h"
#include "geometry/io/import_options.h"

namespace arapd::geometry {

// Reads vertices_npy ((S, n, 3), float32 or float64, rounded to float32) and template_mesh
// (.obj, .ply or .off with n vertices; its faces are the connectivity and its positions the
// rest shape). Throws InputError naming the file for any read error, a shape other than
// (S, n, 3), S == 0, n different from the template's vertex count, or a non-finite coordinate
// (naming the shape index and vertex).
ShapeCollection import_npy_stack(const std::string& vertices_npy, const std::string& template_mesh,
                                 const ImportOptions& options = {});

}  // namespace arapd::geometry
