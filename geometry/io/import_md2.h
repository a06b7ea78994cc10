#pragma once
// Importing a vertex-animated Quake II MD2 model as a mesh ShapeCollection, one shape per
// animation frame, through assimp.
//
// How the frames are obtained: assimp 5.2's MD2 importer returns a single keyframe per import
// (no aiAnimMesh / morph targets) chosen by the AI_CONFIG_IMPORT_MD2_KEYFRAME property. We read
// the frame count and the frame names from the MD2 header ourselves (17 little-endian int32:
// ..., num_frames at byte 40, ofs_frames at byte 56; each frame starts with scale[3],
// translate[3] and a 16-byte name) and import the file once per frame with that property set.
// assimp emits triangle corners unwelded, in the same order for every frame (triangle t's
// corner k is vertex 3 t + k), with y and z swapped (a mirror; the MD2 winding is clockwise, so
// the result is counter-clockwise from outside). Coordinates are in the model's units (Quake
// units, about an inch); sydney.md2 and faerie.md2 come out standing along z, about 55 units
// tall, so normalize with up_axis = 2. Welding recovers exactly the MD2 vertex table for them
// (342 and 366 vertices): no two MD2 vertices coincide in every frame.

#include <string>

#include "geometry/collection/shape_collection.h"
#include "geometry/io/import_options.h"

namespace arapd::geometry {

struct ImportMd2Options {
  // Corners are welded into one vertex when their positions agree in every frame: exactly
  // (bitwise, -0 == +0) when 0, else when they round to the same cell of this size (source
  // units) in every frame (a quantization: two corners closer than this but on either side of
  // a cell boundary stay apart).
  double weld_tolerance = 0.0;
  // Flip every triangle when the first frame's signed volume is negative, so faces are
  // counter-clockwise seen from outside (types.h); assimp's y/z swap mirrors the model.
  bool orient_outward = true;
  // Remove faces until every edge has at most two faces (the mesh kernels and OpenMesh need an
  // edge-manifold template), greedily: among the faces on an edge with three or more faces, the
  // one with the most such edges, then the most boundary edges (a dangling membrane), then the
  // last in the file. sydney.md2 has two caps of three triangles over rings of five vertices
  // that other faces already close (10 edges in three faces); the 6 cap faces are removed and
  // its boundary stays the same 7 edges (faerie.md2: also 6 faces). When false, such a model
  // fails validation.
  bool remove_non_manifold_faces = true;
};

// One shape per frame of the MD2 file at path (S = the header's num_frames, in file order;
// manifest.shape_names are the frame names). The template is the first frame after welding.
// Faces whose corners weld into fewer than three vertices are dropped, then non-manifold faces
// (remove_non_manifold_faces); manifest.attributes records "md2_frames", "md2_triangles",
// "md2_corners", "md2_dropped_faces", "md2_removed_non_manifold_faces" and "md2_flipped".
// Vertices no remaining face uses are kept (so n is the number of welded corners). Throws
// InputError naming the file when it is missing, empty, not an MD2 file (bad magic), has no frames,
// or assimp fails on a frame (naming the frame).
ShapeCollection import_md2(const std::string& path, const ImportOptions& options = {},
                           const ImportMd2Options& md2_options = {});

// False in builds without assimp (ARAPD_WITH_ASSIMP=OFF, e.g. scripts/gpu-build.sh), where
// import_md2 checks the file's header and then throws InputError saying so.
bool import_md2_available();

}  // namespace arapd::geometry
