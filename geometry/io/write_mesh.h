#pragma once
// Writing triangle meshes to OBJ, PLY and OFF files through OpenMesh.

#include <string>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct WriteMeshOptions {
  bool binary = false;  // binary PLY (ignored for OBJ and OFF, which are ASCII)
  int precision = 9;    // significant digits of ASCII coordinates (OpenMesh's writers
                        // store float32, which 9 digits round-trip)
};

// Writes mesh to path; the format comes from the extension (.obj, .ply, .off). The file is
// written under a temporary name in the same folder and renamed, so a failure leaves no partial
// file. Throws InputError for NaN/Inf coordinates or out-of-range indices (nothing is written),
// OutputError naming the reason (a full disk, a read-only folder) when the file cannot be written.
void write_mesh(const std::string& path, const TriMesh& mesh, const WriteMeshOptions& options = {});

}  // namespace arapd::geometry
