#pragma once
// The dataset folder (DESIGN.md section 4): a collection of S shapes in correspondence (meshes
// sharing one connectivity) or S point clouds, in a folder a numpy user can read without our
// code:
//
//   manifest.json   what the folder holds (CollectionManifest, keys listed below)
//   template.ply    kind "mesh": connectivity and rest shape (binary PLY, n vertices)
//   vertices.npy    kind "mesh": (S, n, 3) float32
//   points.npy      kind "points": (S, m, 3) float32
//   normals.npy     kind "points", optional: (S, m, 3) float32 unit normals
//   params.npy      optional: (S, P) float32, P = manifest parameter_names
//   split.json      {"train": [..], "test": [..], "seed": s, "test_fraction": f}
//
// Other files (a skeleton, skinning weights, ...) may sit beside these; reading lists them in
// ShapeCollection::extra_files and writing can add them (WriteShapeCollectionOptions).
//
// manifest.json keys (format_version 1), all required unless marked optional:
//   "format_version": 1
//   "name": string
//   "kind": "mesh" | "points"
//   "units": string ("m", "mm", "as in source", ...)
//   "family": string ("human", "animal", "imported", ...)
//   "source": string, free text (where the shapes came from)
//   "parameter_names": [string] (empty when there is no params.npy)
//   "counts": {"shapes": S, "vertices": n, "faces": F} for meshes,
//             {"shapes": S, "points": m} for points, plus "train" and "test" (split sizes)
//   "files": {"template": "template.ply", "vertices": "vertices.npy", "params": "params.npy",
//             "normals": "normals.npy", "split": "split.json"} (only the files present)
//   "normalization": {"applied": bool, "scale": x, "up_axis": "x"|"y"|"z",
//                     "target_height": h, "source_units": string}
//   "shape_names": [string] (optional; S entries, e.g. the source file of each shape)
//   "attributes": {string: string} (optional; free key/values of the family or importer)

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "geometry/core/shape_stack.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

inline constexpr int kShapeCollectionFormatVersion = 1;

enum class CollectionKind {
  kMesh,    // shapes in correspondence sharing template.ply's connectivity
  kPoints,  // independent point clouds (no correspondence), optional normals
};

// What a rescaling of the source data did (see normalize_height in import_options.h).
struct Normalization {
  bool applied = false;      // false: coordinates are the source's
  double scale = 1.0;        // coordinates = scale * source coordinates
  int up_axis = 1;           // 0 = x, 1 = y, 2 = z: the axis whose extent is the height
  double target_height = 0;  // mean height after scaling, in `units`
  std::string source_units;  // units before scaling ("as in source" when unknown)
};

struct CollectionManifest {
  std::string name;                               // short identifier of the collection
  CollectionKind kind = CollectionKind::kMesh;    // mesh or points
  std::string units = "as in source";             // units of every coordinate
  std::string family = "imported";                // "human", "animal", "imported", ...
  std::string source;                             // free text: where the shapes came from
  std::vector<std::string> parameter_names;       // names of the P columns of params.npy
  Normalization normalization;                    // rescaling applied on import, if any
  std::vector<std::string> shape_names;           // empty or S names (e.g. source file names)
  std::map<std::string, std::string> attributes;  // free key/values (e.g. "skeleton": "skel.bvh")
};

// Seeded train/test partition of shape indices 0..S-1.
struct Split {
  std::vector<std::int64_t> train;  // ascending when drawn by make_split
  std::vector<std::int64_t> test;   // likewise; disjoint from train
  std::uint64_t seed = 0;           // seed that drew it (make_split)
  double test_fraction = 0.0;       // requested fraction of test shapes
};

struct ShapeCollection {
  CollectionManifest manifest;
  // kind mesh: template.ply; F is the shared connectivity (#F by 3, counter-clockwise seen from
  // outside) and V a rest shape (#V = n by 3). Empty for points.
  TriMesh template_mesh;
  // vertices.npy (mesh, n = template_mesh.V.rows()) or points.npy (points): S shapes.
  ShapeStack shapes;
  // normals.npy (points only); empty (num_shapes == 0) when absent, else the shape of `shapes`.
  ShapeStack normals;
  // params.npy: S by P, P = manifest.parameter_names.size(); 0 by 0 when absent.
  RowMatrixXf params;
  Split split;
  // read_shape_collection: the names of the other files and folders found in the folder,
  // sorted (not read). Ignored by write_shape_collection.
  std::vector<std::string> extra_files;
};

// A split of S shapes: round(test_fraction * S) test shapes (clamped to S - 1 when S > 0, so
// training never is empty) drawn by a Fisher-Yates shuffle driven by std::mt19937_64(seed) with
// rejection sampling, so the same (S, test_fraction, seed) gives the same split on every
// platform. Throws InputError unless 0 <= test_fraction < 1 and S >= 0.
Split make_split(std::int64_t num_shapes, double test_fraction, std::uint64_t seed);

// Checks that collection could be written and read back: required manifest strings non-empty,
// kind-specific members present and of matching shapes (S agrees across shapes, normals,
// params and the split; n matches the template), template indices in range, every coordinate,
// normal and parameter finite, split indices in [0, S), unique and disjoint, shape_names empty
// or S long. Throws InputError("<context>: ...") naming the member (or file), the shape index
// and what was expected.
void validate_shape_collection(const ShapeCollection& collection,
                               const std::string& context = "shape collection");

struct WriteShapeCollectionOptions {
  // Replace an existing non-empty folder (atomically where the OS can exchange two folders,
  // otherwise by two renames). When false such a folder is an error; an empty one is replaced.
  bool overwrite = false;
  // Called with the temporary folder after our files are written and before it is renamed into
  // place: write extra files (skeleton, weights, ...) there. Throwing aborts the write and
  // leaves nothing behind.
  std::function<void(const std::string& temp_dir)> write_extra_files;
  // Store template.ply as binary PLY (smaller, exact float32) or ASCII.
  bool binary_template = true;
};

// Validates collection (validate_shape_collection) and writes it as the folder dir: everything
// goes into a temporary sibling folder that is renamed to dir at the end, so a failure (bad
// data, full disk, a throwing write_extra_files) leaves no partial output. The parent of dir
// must exist. Throws InputError for invalid data or an existing non-empty dir without
// overwrite, std::runtime_error for file system failures.
void write_shape_collection(const std::string& dir, const ShapeCollection& collection,
                            const WriteShapeCollectionOptions& options = {});

// Reads and validates the folder dir: manifest.json (every key of the right type), the files
// its kind needs, and their agreement (S across files, n with the template and the counts,
// split indices in range and disjoint), then validate_shape_collection. Throws InputError
// naming the file and field and what was expected.
ShapeCollection read_shape_collection(const std::string& dir);

}  // namespace arapd::geometry
