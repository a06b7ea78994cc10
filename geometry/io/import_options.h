#pragma once
// Options shared by the importers (import_mesh_folder.h, import_npy_stack.h, import_md2.h,
// import_point_folder.h) and the optional rescaling of an imported collection to a target
// height (DESIGN.md section 4: keep the source units and record them, or normalize and record
// what was applied).

#include <cstdint>
#include <optional>
#include <string>

#include "geometry/collection/shape_collection.h"

namespace arapd::geometry {

struct NormalizeHeightOptions {
  double target_height = 1.7;      // mean height after scaling, in target_units (1.7 m: a person)
  int up_axis = 1;                 // 0 = x, 1 = y, 2 = z; height = max - min of this coordinate
  std::string target_units = "m";  // units recorded in the manifest after scaling
};

struct ImportOptions {
  std::string name;                    // collection name; empty: the source file or folder stem
  std::string units = "as in source";  // units of the source coordinates, recorded as is
  std::string family = "imported";     // manifest family
  std::optional<NormalizeHeightOptions> normalize;  // unset: coordinates stay as in the source
  double test_fraction = 0.1;    // share of test shapes in the stored split, [0, 1)
  std::uint64_t split_seed = 0;  // seed of make_split
};

// Scales every coordinate of collection (shapes and template_mesh.V; normals are unchanged)
// by s = target_height / mean over shapes of (max - min of the up_axis coordinate), so the mean
// height becomes target_height, and records it in manifest.normalization (source_units = the
// previous manifest.units, which becomes target_units). Returns s. Throws InputError when the
// collection is empty, the axis is not 0..2, target_height is not positive, or every shape is
// flat along the axis.
double normalize_height(ShapeCollection& collection, const NormalizeHeightOptions& options);

namespace detail {
// Fills the manifest fields and the split an importer shares (name, units, family, split) and
// applies options.normalize; then validates the collection. default_name is used when
// options.name is empty.
void finish_import(ShapeCollection& collection, const ImportOptions& options,
                   const std::string& default_name, const std::string& source);
// The stem of a file or folder path ("/a/b/sydney.md2" -> "sydney", "/a/frames/" -> "frames").
std::string default_collection_name(const std::string& path);
}  // namespace detail

}  // namespace arapd::geometry
