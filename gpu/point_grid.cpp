#include "gpu/point_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace arapd::gpu {
namespace {

// Side and cell counts of one shape's grid from its bounding box (see point_grid.h).
void size_grid(const float lo[3], const float hi[3], std::int64_t n, PointGrid& g) {
  double extent[3], largest = 0.0;
  for (int a = 0; a < 3; ++a) {
    extent[a] = static_cast<double>(hi[a]) - static_cast<double>(lo[a]);
    largest = std::max(largest, extent[a]);
  }
  if (largest <= 0.0) {  // every point coincides: one cell
    g.h = 1.0f;
    g.dims[0] = g.dims[1] = g.dims[2] = 1;
    return;
  }
  double volume = 1.0;
  for (double e : extent) volume *= std::max(e, largest / 64.0);
  // (Measured on lavapipe, 2026-12-16, Chamfer cost matrix of deformed spheres: 0.7x to 2x this
  // volume per cell is as fast, 0.5x and 4x-8x slower; fewer rows per query are paid for by
  // more points per row.)
  double h = std::cbrt(volume / static_cast<double>(std::max<std::int64_t>(n, 1)));
  h = std::max(h, largest / kMaxCellsPerAxis);
  // Stored in float32 and rounded up, so that dims * h (in float) covers every extent.
  float hf = static_cast<float>(h);
  if (static_cast<double>(hf) < h) hf = std::nextafter(hf, std::numeric_limits<float>::max());
  g.h = hf;
  for (int a = 0; a < 3; ++a) {
    const double cells = std::ceil(extent[a] / static_cast<double>(hf));
    g.dims[a] = static_cast<std::uint32_t>(std::clamp(cells, 1.0, double{kMaxCellsPerAxis}));
  }
}

// Cell of a point along one axis, clamped into the grid (points on the far face belong to the
// last cell). The same float32 arithmetic as the shader's query cell.
std::uint32_t axis_cell(float x, float origin, float h, std::uint32_t dims) {
  const float c = std::floor((x - origin) / h);
  if (!(c > 0.0f)) return 0;
  return std::min(static_cast<std::uint32_t>(std::min(c, 1e9f)), dims - 1);
}

}  // namespace

PointGrids build_point_grids(const float* points, std::int64_t shapes, std::int64_t points_each,
                             std::uint32_t first_point, std::uint32_t first_cell) {
  PointGrids out;
  out.grids.resize(static_cast<std::size_t>(shapes));
  out.points.resize(static_cast<std::size_t>(3 * shapes * points_each));
  std::vector<std::uint32_t> cell_of(static_cast<std::size_t>(points_each));
  std::vector<std::uint32_t> fill;
  for (std::int64_t s = 0; s < shapes; ++s) {
    const float* p = points + 3 * s * points_each;
    float lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::numeric_limits<float>::infinity();
      hi[a] = -std::numeric_limits<float>::infinity();
    }
    for (std::int64_t i = 0; i < 3 * points_each; ++i) {
      if (!std::isfinite(p[i])) {
        throw std::invalid_argument("build_point_grids: shape " + std::to_string(s) +
                                    " has a non-finite coordinate");
      }
      lo[i % 3] = std::min(lo[i % 3], p[i]);
      hi[i % 3] = std::max(hi[i % 3], p[i]);
    }
    PointGrid& g = out.grids[static_cast<std::size_t>(s)];
    g = {};
    if (points_each == 0) lo[0] = lo[1] = lo[2] = hi[0] = hi[1] = hi[2] = 0.0f;
    size_grid(lo, hi, points_each, g);
    std::copy(lo, lo + 3, g.origin);
    const std::size_t cells = std::size_t{g.dims[0]} * g.dims[1] * g.dims[2];
    g.cell_offset = first_cell + static_cast<std::uint32_t>(out.cell_start.size());
    g.point_offset = first_point + static_cast<std::uint32_t>(s * points_each);
    g.count = static_cast<std::uint32_t>(points_each);

    // Counting sort of the points by cell (x fastest).
    const std::size_t start = out.cell_start.size();
    out.cell_start.resize(start + cells + 1, 0);
    std::uint32_t* counts = out.cell_start.data() + start;
    for (std::int64_t i = 0; i < points_each; ++i) {
      const float* x = p + 3 * i;
      const std::uint32_t c =
          axis_cell(x[0], g.origin[0], g.h, g.dims[0]) +
          g.dims[0] * (axis_cell(x[1], g.origin[1], g.h, g.dims[1]) +
                       g.dims[1] * axis_cell(x[2], g.origin[2], g.h, g.dims[2]));
      cell_of[static_cast<std::size_t>(i)] = c;
      ++counts[c + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) counts[c + 1] += counts[c];
    fill.assign(counts, counts + cells);
    float* sorted = out.points.data() + 3 * s * points_each;
    for (std::int64_t i = 0; i < points_each; ++i) {
      const std::uint32_t at = fill[cell_of[static_cast<std::size_t>(i)]]++;
      std::copy(p + 3 * i, p + 3 * i + 3, sorted + 3 * std::size_t{at});
    }
  }
  return out;
}

float grid_nearest_sq(const PointGrids& grids, std::size_t gi, const float q[3]) {
  const PointGrid& g = grids.grids[gi];
  float best = std::numeric_limits<float>::infinity();
  if (g.count == 0) return best;
  // Query cell, unclamped but kept within +-2^20 so the integer arithmetic cannot overflow.
  int c[3], dims[3], r0 = 0;
  for (int a = 0; a < 3; ++a) {
    const float f = std::floor((q[a] - g.origin[a]) / g.h);
    c[a] = static_cast<int>(std::clamp(f, -1048576.0f, 1048576.0f));
    dims[a] = static_cast<int>(g.dims[a]);
    r0 = std::max(r0, std::max(-c[a], c[a] - (dims[a] - 1)));
  }
  const std::uint32_t* cell_start = grids.cell_start.data() + g.cell_offset;
  const float* points = grids.points.data() + 3 * std::size_t{g.point_offset};
  // Points of the cells x0..x1 (inclusive) of row (y, z): contiguous in the sorted order.
  const auto scan_run = [&](int x0, int x1, int y, int z) {
    const int row = dims[0] * (y + dims[1] * z);
    for (std::uint32_t i = cell_start[row + x0]; i < cell_start[row + x1 + 1]; ++i) {
      const float dx = q[0] - points[3 * i], dy = q[1] - points[3 * i + 1],
                  dz = q[2] - points[3 * i + 2];
      best = std::min(best, dx * dx + dy * dy + dz * dz);
    }
  };
  // A first bound: the points on either side of q's (clamped) cell in the sorted order.
  {
    int cc[3];
    for (int a = 0; a < 3; ++a) cc[a] = std::clamp(c[a], 0, dims[a] - 1);
    const std::uint32_t first = cell_start[cc[0] + dims[0] * (cc[1] + dims[1] * cc[2])];
    for (const std::uint32_t i : {std::min(first, g.count - 1), std::max(first, 1u) - 1}) {
      const float dx = q[0] - points[3 * i], dy = q[1] - points[3 * i + 1],
                  dz = q[2] - points[3 * i + 2];
      best = std::min(best, dx * dx + dy * dy + dz * dz);
    }
  }
  // Distance from coordinate v to the slab of cell i along axis a (0 inside it).
  const auto gap = [&](int a, int i, float v) {
    const float lo = g.origin[a] + static_cast<float>(i) * g.h;
    const float hi = g.origin[a] + static_cast<float>(i + 1) * g.h;
    return std::max(0.0f, std::max(lo - v, v - hi));
  };
  // The first step visits the whole block of radius max(r0, 1) (every row a face), then shells.
  const int r_first = std::max(r0, 1);
  for (int r = r_first;; ++r) {
    for (int z = std::max(c[2] - r, 0); z <= std::min(c[2] + r, dims[2] - 1); ++z) {
      const bool z_face = z == c[2] - r || z == c[2] + r;
      const float gz = gap(2, z, q[2]);
      for (int y = std::max(c[1] - r, 0); y <= std::min(c[1] + r, dims[1] - 1); ++y) {
        int x0 = std::max(c[0] - r, 0), x1 = std::min(c[0] + r, dims[0] - 1);
        if (x0 > x1) continue;
        // Rows and cells that cannot hold a point nearer than best are skipped.
        const float gy = gap(1, y, q[1]);
        const float yz = gy * gy + gz * gz;
        if (yz >= best) continue;
        // The cells of the row within s = sqrt(best - yz) of q in x, [lo, hi], one computation
        // for every row as in the shader: a face of the shell takes the run [max(x0, lo),
        // min(x1, hi)], any other row its end cells where they lie in [lo, hi].
        const float s = std::sqrt(best - yz);
        const int lo =
            static_cast<int>(std::max(std::floor((q[0] - s - g.origin[0]) / g.h), -1048576.0f));
        const int hi =
            static_cast<int>(std::min(std::floor((q[0] + s - g.origin[0]) / g.h), 1048576.0f));
        if (r == r_first || z_face || y == c[1] - r || y == c[1] + r) {
          x0 = std::max(x0, lo);
          x1 = std::min(x1, hi);
          if (x0 <= x1) scan_run(x0, x1, y, z);
        } else {
          const int xa = c[0] - r, xb = c[0] + r;
          if (xa >= std::max(lo, 0)) scan_run(xa, xa, y, z);
          if (xb <= std::min(hi, dims[0] - 1)) scan_run(xb, xb, y, z);
        }
      }
    }
    // Distance from q to the nearest face of the visited block of cells that has cells beyond it.
    float bound = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (c[a] - r > 0) {
        bound = std::min(bound, q[a] - (g.origin[a] + static_cast<float>(c[a] - r) * g.h));
      }
      if (c[a] + r < dims[a] - 1) {
        bound = std::min(bound, g.origin[a] + static_cast<float>(c[a] + r + 1) * g.h - q[a]);
      }
    }
    if (bound == std::numeric_limits<float>::infinity()) break;  // the block covers the grid
    bound -= kShellSlack * g.h;
    if (bound > 0.0f && best <= bound * bound) break;
  }
  return best;
}

}  // namespace arapd::gpu
