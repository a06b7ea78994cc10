#pragma once
// Importing a folder of point clouds (PLY, XYZ; optional normals) as a points ShapeCollection
// for the implicit path (DESIGN.md section 4). Clouds are independent: no correspondence.

#include <cstdint>
#include <string>

#include "geometry/collection/shape_collection.h"
#include "geometry/io/import_options.h"

namespace arapd::geometry {

struct ImportPointFolderOptions {
  // Points per shape m. 0: every file must have the same number of points (the first file's),
  // else InputError naming the first file that differs. > 0: a cloud with more than m points
  // keeps a seeded uniform random subset of m of them (in file order); a cloud with fewer than
  // m points is rejected (repeating points would distort the sampling density).
  std::int64_t num_points = 0;
  // Seed of the subsets: shape s uses std::mt19937_64 seeded from (seed, s), with rejection
  // sampling, so a result does not depend on the other files or the standard library.
  std::uint64_t seed = 0;
};

// Reads every .ply and .xyz file directly in dir (any case; names starting with '.' and other
// files ignored), sorted by file name (byte-wise), one shape per file, through read_point_set.
// Normals are kept when every file has them; some files with and some without is an
// InputError naming the first file that differs. manifest.shape_names holds the file names.
// Throws InputError for an empty folder and read_point_set's errors (empty, malformed, NaN).
ShapeCollection import_point_folder(const std::string& dir, const ImportOptions& options = {},
                                    const ImportPointFolderOptions& point_options = {});

}  // namespace arapd::geometry
