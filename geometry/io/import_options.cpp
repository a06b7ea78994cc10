#include "geometry/io/import_options.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "geometry/core/error.h"

namespace arapd::geometry {

double normalize_height(ShapeCollection& collection, const NormalizeHeightOptions& options) {
  const int axis = options.up_axis;
  if (axis < 0 || axis > 2) {
    throw InputError("normalize_height: up_axis " + std::to_string(axis) +
                     " is not 0 (x), 1 (y) or 2 (z)");
  }
  if (!(options.target_height > 0 && std::isfinite(options.target_height))) {
    throw InputError("normalize_height: target_height must be positive");
  }
  ShapeStack& shapes = collection.shapes;
  if (shapes.num_shapes <= 0 || shapes.num_points <= 0) {
    throw InputError("normalize_height: the collection holds no shapes");
  }
  double sum = 0;
  for (std::int64_t s = 0; s < shapes.num_shapes; ++s) {
    const auto column = shapes.shape(s).col(axis);
    sum += static_cast<double>(column.maxCoeff()) - static_cast<double>(column.minCoeff());
  }
  const double mean = sum / static_cast<double>(shapes.num_shapes);
  if (!(mean > 0 && std::isfinite(mean))) {
    throw InputError("normalize_height: the shapes have no extent along axis " +
                     std::to_string(axis) + " (mean height " + std::to_string(mean) + ")");
  }
  const double scale = options.target_height / mean;
  for (float& v : shapes.data) v = static_cast<float>(v * scale);
  collection.template_mesh.V *= scale;
  Normalization& n = collection.manifest.normalization;
  n.applied = true;
  n.scale *= scale;  // composes with an earlier normalization
  n.up_axis = axis;
  n.target_height = options.target_height;
  if (n.source_units.empty()) n.source_units = collection.manifest.units;
  collection.manifest.units = options.target_units;
  return scale;
}

namespace detail {

void finish_import(ShapeCollection& c, const ImportOptions& options,
                   const std::string& default_name, const std::string& source) {
  c.manifest.name = options.name.empty() ? default_name : options.name;
  c.manifest.units = options.units;
  c.manifest.family = options.family;
  c.manifest.source = source;
  c.manifest.normalization = Normalization{};
  c.manifest.normalization.source_units = options.units;
  if (options.normalize) normalize_height(c, *options.normalize);
  c.split = make_split(c.shapes.num_shapes, options.test_fraction, options.split_seed);
  validate_shape_collection(c, "import of " + source);
}

std::string default_collection_name(const std::string& path) {
  std::filesystem::path p = std::filesystem::absolute(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  const std::string stem =
      std::filesystem::is_directory(p) ? p.filename().string() : p.stem().string();
  return stem.empty() ? "collection" : stem;
}

}  // namespace detail
}  // namespace arapd::geometry
