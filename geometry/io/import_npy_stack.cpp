#include "geometry/io/import_npy_stack.h"

#include <cmath>

#include "geometry/core/error.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"

namespace arapd::geometry {

ShapeCollection import_npy_stack(const std::string& vertices_npy, const std::string& template_mesh,
                                 const ImportOptions& options) {
  ShapeCollection c;
  c.manifest.kind = CollectionKind::kMesh;
  c.shapes = read_npy_shape_stack(vertices_npy);
  const std::string where = "import_npy_stack: '" + vertices_npy + "'";
  if (c.shapes.num_shapes == 0 || c.shapes.num_points == 0) {
    throw InputError(where + " has shape (" + std::to_string(c.shapes.num_shapes) + ", " +
                     std::to_string(c.shapes.num_points) + ", 3), expected at least one shape " +
                     "of at least one vertex");
  }
  for (std::size_t k = 0; k < c.shapes.data.size(); ++k) {
    if (!std::isfinite(c.shapes.data[k])) {
      const auto point = static_cast<std::int64_t>(k / 3);
      throw InputError(where + " shape " + std::to_string(point / c.shapes.num_points) +
                       " (vertex " + std::to_string(point % c.shapes.num_points) +
                       ") has a non-finite coordinate");
    }
  }
  c.template_mesh = read_mesh(template_mesh);
  if (c.template_mesh.V.rows() != c.shapes.num_points) {
    throw InputError(where + " has " + std::to_string(c.shapes.num_points) +
                     " vertices per shape but the template '" + template_mesh + "' has " +
                     std::to_string(c.template_mesh.V.rows()) + "; expected them to match");
  }
  detail::finish_import(c, options, detail::default_collection_name(vertices_npy),
                        "npy stack '" + vertices_npy + "' with template '" + template_mesh + "'");
  return c;
}

}  // namespace arapd::geometry
