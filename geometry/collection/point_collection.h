#pragma once
// The point-cloud variant of a mesh collection (DESIGN.md section 4): independent area-uniform
// samples per shape, with normals, optional noise, and optional partial views, for the implicit
// path and for conditional generation.

#include <cstdint>

#include "geometry/collection/shape_collection.h"

namespace arapd::geometry {

struct PointCollectionOptions {
  Index points = 2048;     // samples per shape
  std::uint64_t seed = 0;  // each shape draws from seed + shape index: no correspondences
  // Std-dev of Gaussian noise added to each coordinate, in the data's units. Normals stay those
  // of the noise-free surface.
  double noise = 0.0;
  // Keep only the side facing a random viewpoint per shape: a direction uniform on the sphere,
  // at 3 times the shape's bounding-box diagonal from its centre; a sample is kept when its
  // normal faces the viewpoint, n . (view - p) > 0. This is back-face culling, an approximation
  // of visibility that ignores occlusion (exact for convex shapes only).
  bool partial = false;
};

// Samples every shape of a mesh collection (kind mesh): area-uniform points with the unit
// normals of their triangles (sample_surface, SampleNormals::kFace; without a partial view
// shape k gets exactly sample_surface(shape k, points, seed + k)). The result has kind points,
// the same manifest fields (family, units, parameter names, shape names; attributes gain
// points_*), params and split, no template, and shapes of exactly options.points points
// (partial views draw candidates until that many front-facing samples exist). Throws
// InputError for a points collection, points < 1 or a negative or non-finite noise.
ShapeCollection make_point_collection(const ShapeCollection& meshes,
                                      const PointCollectionOptions& options = {});

}  // namespace arapd::geometry
