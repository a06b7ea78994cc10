#pragma once
// Dense scalar fields sampled on an axis-aligned regular grid (signed distances, occupancies),
// the input of marching_cubes.
//
// Memory layout: z fastest. Sample (i, j, k) is values[(i * ny + j) * nz + k], which is what a
// numpy user gets from a C-order float32 array of shape (nx, ny, nz) indexed [i, j, k]; so a
// torch/numpy SDF grid can be passed without a copy. Sample (i, j, k) sits at
// origin + (i * spacing.x, j * spacing.y, k * spacing.z): i runs along x, j along y, k along z.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Where the samples of a grid sit in space, in the units of the output mesh.
struct GridBox {
  Eigen::RowVector3d origin = Eigen::RowVector3d::Zero();   // position of sample (0, 0, 0)
  Eigen::RowVector3d spacing = Eigen::RowVector3d::Ones();  // sample distance along x, y, z, > 0
};

// The box of numpy.linspace(lo[a], hi[a], n[a]) along each axis a: the first sample sits at lo
// and the last at hi (corner-aligned samples, as in skimage's `spacing` convention). An axis with
// a single sample gets spacing 1.
inline GridBox grid_box_from_corners(const Eigen::RowVector3d& lo, const Eigen::RowVector3d& hi,
                                     Index nx, Index ny, Index nz) {
  const Index n[3] = {nx, ny, nz};
  GridBox box;
  box.origin = lo;
  for (int a = 0; a < 3; ++a) box.spacing[a] = n[a] > 1 ? (hi[a] - lo[a]) / (n[a] - 1) : 1.0;
  return box;
}

// Read-only view of an nx by ny by nz float32 grid, z fastest (see the file comment). The caller
// keeps `values` alive while the view is used.
struct ScalarGridView {
  const float* values = nullptr;  // nx * ny * nz samples, z fastest
  Index nx = 0;                   // samples along x (index i)
  Index ny = 0;                   // samples along y (index j)
  Index nz = 0;                   // samples along z (index k)
  GridBox box;                    // sample positions

  std::int64_t num_values() const {
    return static_cast<std::int64_t>(nx) * static_cast<std::int64_t>(ny) * nz;
  }
  std::int64_t linear_index(Index i, Index j, Index k) const {
    return (static_cast<std::int64_t>(i) * ny + j) * nz + k;
  }
  float at(Index i, Index j, Index k) const { return values[linear_index(i, j, k)]; }
  // Position of sample (i, j, k).
  Eigen::RowVector3d position(Index i, Index j, Index k) const {
    return box.origin + Eigen::RowVector3d(i, j, k).cwiseProduct(box.spacing);
  }
};

// An owning grid with the same layout; view() lends it to marching_cubes.
struct ScalarGrid {
  std::vector<float> values;  // nx * ny * nz samples, z fastest
  Index nx = 0;               // samples along x (index i)
  Index ny = 0;               // samples along y (index j)
  Index nz = 0;               // samples along z (index k)
  GridBox box;                // sample positions

  ScalarGrid() = default;
  ScalarGrid(Index nx_, Index ny_, Index nz_, const GridBox& box_ = {}, float fill = 0.0f)
      : values(static_cast<std::size_t>(nx_) * ny_ * nz_, fill),
        nx(nx_),
        ny(ny_),
        nz(nz_),
        box(box_) {}

  ScalarGridView view() const { return {values.data(), nx, ny, nz, box}; }
  float& at(Index i, Index j, Index k) { return values[view().linear_index(i, j, k)]; }
  float at(Index i, Index j, Index k) const { return view().at(i, j, k); }
  Eigen::RowVector3d position(Index i, Index j, Index k) const { return view().position(i, j, k); }
};

}  // namespace arapd::geometry
