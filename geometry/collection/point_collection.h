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
  // Partial views per shape (>= 1; > 1 needs partial): cloud k * views + j is view j of shape
  // k, each from its own random viewpoint (view 0 is the single view above); shape names, params
  // and the split follow the shapes (every view of a training shape is a training cloud).
  int views = 1;
};

// A view direction uniform on the unit sphere, a function of `seed` only.
Eigen::Vector3d random_view_direction(std::uint64_t seed);

// One partial view of a mesh (a simulated single-view scan, for the implicit path's partial
// collections and for conditional generation): `points` area-uniform samples of the side of the
// surface facing a viewpoint at 3 times the bounding-box diagonal from the box centre along the
// unit `direction`, with the unit normals of their triangles. A sample is kept when its normal
// faces the viewpoint, n . (view - p) > 0: back-face culling, which ignores occlusion (exact for
// convex shapes only). Candidates are drawn in rounds (round 0 with `seed`, each later round
// with a seed mixed from it) until `points` front-facing samples exist; the first `points` are
// kept, so they stay independent and area-uniform on the visible side. Throws InputError when
// the mesh shows too little surface towards the viewpoint.
PointSet sample_partial_view(const TriMesh& mesh, const Eigen::Vector3d& direction, Index points,
                             std::uint64_t seed);

// Adds Gaussian noise of std `noise` (data units) to every coordinate of `points`, from `seed`.
void add_point_noise(MatrixX3d& points, double noise, std::uint64_t seed);

// Samples every shape of a mesh collection (kind mesh): area-uniform points with the unit
// normals of their triangles (sample_surface, SampleNormals::kFace; without a partial view
// shape k gets exactly sample_surface(shape k, points, seed + k)). The result has kind points,
// the same manifest fields (family, units, parameter names, shape names; attributes gain
// points_*), params and split, no template, and shapes of exactly options.points points
// (partial views draw candidates until that many front-facing samples exist). Throws
// InputError for a points collection, points < 1, views < 1 (or > 1 without partial) or a
// negative or non-finite noise.
// view_directions, when given, receives the unit direction of each cloud's viewpoint (S * views
// rows; zero rows without partial views).
ShapeCollection make_point_collection(const ShapeCollection& meshes,
                                      const PointCollectionOptions& options = {},
                                      MatrixX3d* view_directions = nullptr);

}  // namespace arapd::geometry
