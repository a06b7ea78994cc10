#pragma once
// Coarse-to-fine sampling of an implicit function on a dense grid, for meshing a decoder's
// surface g(x, z) = 0 (issue 18: a 128^3 grid is 2M decoder evaluations, most far from the
// surface). The grid of n = (c - 1) 2^L + 1 samples per axis is sampled at stride 2^L first
// (c^3 samples); a cell of the current stride is refined (all 8 children at half the stride:
// their corners are evaluated) when the signs of its 8 corners differ; when they agree, only
// the children at a corner whose |f| is below `lipschitz` times the child's diagonal are
// refined, the bound under which a function whose gradient norm is at most `lipschitz` (1 for
// a signed distance; the eikonal term makes a trained decoder close to one) can have a zero in
// that child. Samples never evaluated are filled by trilinear interpolation of the corners of
// their cell, which keeps the corners' common sign, so such cells add no crossing.
//
// Exactness: every cell of the finest stride inside a refined coarse cell has all 8 corners
// evaluated, so marching cubes of the result equals marching cubes of the dense grid (same
// vertices, same triangles) wherever the coarse levels saw the surface, i.e. whenever f has no
// zero inside a cell that the test above skipped (guaranteed for a `lipschitz`-Lipschitz f).

#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "geometry/core/scalar_grid.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

// Values of f at points (#P by 3) written to values (#P); called with batches of points.
using GridFunction = std::function<void(const Eigen::Ref<const MatrixX3d>& points,
                                        Eigen::Ref<Eigen::VectorXf> values)>;

struct CoarseToFineOptions {
  int coarse = 17;             // c: samples per axis of the first level (>= 2)
  int levels = 3;              // L: halvings of the stride; n = (c - 1) 2^L + 1 (0 = dense)
  double lipschitz = 1.0;      // assumed bound on |grad f| (> 0); larger refines more
  std::int64_t batch = 65536;  // points per call of f (>= 1)
  float iso = 0.0f;            // the level set of interest
};

struct CoarseToFineGrid {
  ScalarGrid grid;                 // n^3 samples over the box, z fastest
  std::int64_t evaluations = 0;    // samples at which f was called
  std::int64_t dense_samples = 0;  // n^3, what a dense grid would have cost
};

// Samples f over the box from `lo` to `hi` (corner-aligned: the first and last samples sit on
// lo and hi, as grid_box_from_corners). Throws InputError for coarse < 2, levels < 0,
// lipschitz <= 0, batch < 1, a box with hi <= lo on some axis, or a non-finite value of f (the
// message names the point).
CoarseToFineGrid coarse_to_fine_grid(const GridFunction& f, const Eigen::RowVector3d& lo,
                                     const Eigen::RowVector3d& hi,
                                     const CoarseToFineOptions& options = {});

}  // namespace arapd::geometry
