#pragma once
// Uniform-grid nearest-neighbour search over stacks of point sets: the host half of the Vulkan
// Chamfer/Hausdorff grid method (shaders/chamfer_grid.comp), and its reference.
//
// Why a grid: the tiled brute force of shaders/chamfer_hausdorff.comp evaluates every query
// against every target point, O(n^2) per pair; on a CPU-type Vulkan device (lavapipe) that is
// 57-92x slower than the cpu backend's KD-trees at 2048-6890 points (docs/benchmarks.md). A grid
// whose cells hold a few points each visits O(1) cells per query on surface samples, and unlike
// a KD-tree it is built by one counting sort and searched without a stack, which suits a shader.
//
// Each target shape gets its own axis-aligned grid over its bounding box: cubic cells of side h
// with h^3 about (bounding volume / points), each extent floored at 1/64 of the largest so flat
// sets do not collapse the cells, at most kMaxCellsPerAxis cells per axis. Points are sorted by
// cell (x fastest), so the points of a run of cells along x are contiguous; cell_start[c] ..
// cell_start[c + 1] are cell c's points.
//
// Search (grid_nearest_sq, mirrored line by line by the shader): the query's cell c_q =
// floor((q - origin) / h) is not clamped (queries may lie outside the box). Shells of Chebyshev
// radius r = r0, r0 + 1, ... around c_q are visited, r0 being the shell that first meets the
// grid, the first step the whole block of radius max(r0, 1) (every row a face row); best starts at
// the nearer of the two target points on either side of c_q (clamped to the grid) in the sorted
// order, so the first shell is trimmed from the start (an empty own cell, about 1 in 3, left it
// untrimmed). After shell r every unvisited point lies outside the block of cells c_q +- r, so at
// least the distance from q to the nearest face of that block that has cells beyond it; the search
// stops once best <= (that distance - kShellSlack h)^2 (the slack covers float32 rounding of cell
// assignments at a boundary), or when no face has cells beyond it. Within a shell, rows (y, z) and
// cells whose slab lies farther from q than sqrt(best) are skipped: per row, the cells within
// sqrt(best - row distance) of q in x are computed once; a face run is trimmed to them, and the
// two end cells of any other row are taken where they are among them (the shader reads a row's
// cells in one loop). The result is
// the float32 minimum squared distance of brute force, up to float32 rounding of the pruning
// bounds: a point is skipped only when its cell lies farther than best, so at most a point within a
// relative ~1e-7 of best can be missed, changing the minimum by that much.

#include <cstdint>
#include <vector>

namespace arapd::gpu {

constexpr std::uint32_t kMaxCellsPerAxis = 128;
constexpr float kShellSlack = 1e-3f;

// One target shape's grid. Layout mirrored by `struct Grid` of shaders/chamfer_grid.comp
// (std430, 12 x 4 bytes).
struct PointGrid {
  float origin[3];             // bounding-box minimum
  float h;                     // cell side, > 0
  std::uint32_t dims[3];       // cells per axis, 1 .. kMaxCellsPerAxis
  std::uint32_t cell_offset;   // first entry of this grid in cell_start (dims product + 1 entries)
  std::uint32_t point_offset;  // first point of this grid in the sorted points (in points)
  std::uint32_t count;         // points of the shape
  std::uint32_t pad[2];
};
static_assert(sizeof(PointGrid) == 48, "must match struct Grid of shaders/chamfer_grid.comp");

// The grids of every shape of a stack: shapes x points x 3 float32 (row-major, as
// geometry::ShapeStackView).
struct PointGrids {
  std::vector<PointGrid> grids;           // one per shape
  std::vector<std::uint32_t> cell_start;  // per grid: point index (within the shape) of each
                                          // cell's first point, then the shape's count
  std::vector<float> points;              // all shapes' points, each shape sorted by cell
};

// Builds one grid per shape. `first_point` is added to every grid's point_offset (where these
// sorted points will sit in a shared buffer) and `first_cell` to cell_offset. Throws
// std::invalid_argument for a non-finite coordinate (the callers validate first; this is a guard).
PointGrids build_point_grids(const float* points, std::int64_t shapes, std::int64_t points_each,
                             std::uint32_t first_point = 0, std::uint32_t first_cell = 0);

// Float32 minimum squared distance from q to the points of grids.grids[g] (offsets taken
// relative to the vectors of `grids`, i.e. first_point = first_cell = 0). The reference of the
// shader's search; +inf for an empty shape.
float grid_nearest_sq(const PointGrids& grids, std::size_t g, const float q[3]);

}  // namespace arapd::gpu
