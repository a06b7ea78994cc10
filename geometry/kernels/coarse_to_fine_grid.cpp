#include "geometry/kernels/coarse_to_fine_grid.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// Evaluates f at the listed samples (linear indices of the grid), in batches.
void evaluate(const GridFunction& f, const ScalarGridView& view, float* values,
              const std::vector<std::int64_t>& samples, std::int64_t batch) {
  MatrixX3d points;
  Eigen::VectorXf out;
  for (std::size_t begin = 0; begin < samples.size(); begin += std::size_t(batch)) {
    const std::size_t end = std::min(samples.size(), begin + std::size_t(batch));
    const Eigen::Index count = Eigen::Index(end - begin);
    points.resize(count, 3);
    out.resize(count);
    for (Eigen::Index r = 0; r < count; ++r) {
      const std::int64_t s = samples[begin + std::size_t(r)];
      const Index k = Index(s % view.nz), j = Index((s / view.nz) % view.ny),
                  i = Index(s / (std::int64_t(view.nz) * view.ny));
      points.row(r) = view.position(i, j, k);
    }
    f(points, out);
    for (Eigen::Index r = 0; r < count; ++r) {
      if (!std::isfinite(out[r])) {
        std::ostringstream where;
        where << points.row(r);
        throw InputError("coarse_to_fine_grid: f is not finite (" + std::to_string(out[r]) +
                         ") at (" + where.str() + ")");
      }
      values[samples[begin + std::size_t(r)]] = out[r];
    }
  }
}

}  // namespace

CoarseToFineGrid coarse_to_fine_grid(const GridFunction& f, const Eigen::RowVector3d& lo,
                                     const Eigen::RowVector3d& hi,
                                     const CoarseToFineOptions& options) {
  if (options.coarse < 2 || options.levels < 0 || options.levels > 12 || !(options.lipschitz > 0) ||
      options.batch < 1)
    throw InputError(
        "coarse_to_fine_grid: needs coarse >= 2, 0 <= levels <= 12, lipschitz > 0 and "
        "batch >= 1");
  for (int a = 0; a < 3; ++a)
    if (!(hi[a] > lo[a]) || !std::isfinite(lo[a]) || !std::isfinite(hi[a]))
      throw InputError("coarse_to_fine_grid: the box must have hi > lo on every axis");
  const std::int64_t stride0 = std::int64_t(1) << options.levels;
  const Index n = Index((options.coarse - 1) * stride0 + 1);
  CoarseToFineGrid out;
  out.grid = ScalarGrid(n, n, n, grid_box_from_corners(lo, hi, n, n, n));
  out.dense_samples = std::int64_t(n) * n * n;
  const ScalarGridView view = out.grid.view();
  float* values = out.grid.values.data();
  std::vector<char> known(std::size_t(out.dense_samples), 0);
  auto index = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    return (i * n + j) * n + k;
  };
  const float iso = options.iso;

  // Level 0: every sample at the coarse stride.
  std::vector<std::int64_t> to_evaluate;
  for (std::int64_t i = 0; i < n; i += stride0)
    for (std::int64_t j = 0; j < n; j += stride0)
      for (std::int64_t k = 0; k < n; k += stride0) to_evaluate.push_back(index(i, j, k));
  evaluate(f, view, values, to_evaluate, options.batch);
  out.evaluations += std::int64_t(to_evaluate.size());
  for (std::int64_t s : to_evaluate) known[std::size_t(s)] = 1;

  // Cells of the current stride, by their lowest corner.
  std::vector<std::array<std::int64_t, 3>> cells;
  for (std::int64_t i = 0; i + stride0 < n; i += stride0)
    for (std::int64_t j = 0; j + stride0 < n; j += stride0)
      for (std::int64_t k = 0; k + stride0 < n; k += stride0) cells.push_back({i, j, k});

  const double cell_diagonal = view.box.spacing.norm();  // of a stride-1 cell
  // Fills the samples of cell c (stride `stride`) that f has not given by trilinear
  // interpolation of its corners: where the corners share a sign the filled samples keep it, so
  // the cell adds no crossing. A later evaluation overwrites a filled sample.
  auto fill = [&](const std::array<std::int64_t, 3>& c, std::int64_t stride) {
    float corner[8];
    for (int q = 0; q < 8; ++q)
      corner[q] = values[index(c[0] + ((q >> 2) & 1) * stride, c[1] + ((q >> 1) & 1) * stride,
                               c[2] + (q & 1) * stride)];
    for (std::int64_t di = 0; di <= stride; ++di)
      for (std::int64_t dj = 0; dj <= stride; ++dj)
        for (std::int64_t dk = 0; dk <= stride; ++dk) {
          const std::int64_t s = index(c[0] + di, c[1] + dj, c[2] + dk);
          if (known[std::size_t(s)]) continue;
          const double x = double(di) / stride, y = double(dj) / stride, z = double(dk) / stride;
          double v = 0;
          for (int q = 0; q < 8; ++q)
            v += corner[q] * ((q >> 2) & 1 ? x : 1 - x) * ((q >> 1) & 1 ? y : 1 - y) *
                 (q & 1 ? z : 1 - z);
          values[s] = float(v);
        }
  };
  for (std::int64_t stride = stride0; stride >= 1; stride /= 2) {
    // Which parts of each cell of this stride can hold the surface. A cell whose corners differ
    // in sign: all of it (its 8 children at half the stride are refined). A cell whose corners
    // share a sign: only the children at a corner with |f - iso| below `margin` = lipschitz
    // times the child's diagonal, since every point of a child lies within that diagonal of
    // the child's corner at the parent's corner; the other children are filled. (The rule
    // before 2026-12-25 refined all 8 children of a cell once any corner was below `margin`.)
    const double margin = options.lipschitz * 0.5 * cell_diagonal * double(stride);
    std::vector<std::array<std::int64_t, 3>> children;
    std::vector<std::int64_t> corners_to_evaluate;
    for (const auto& c : cells) {
      bool inside = false, outside = false;
      std::array<bool, 8> near{};
      bool any_near = false;
      for (int corner = 0; corner < 8; ++corner) {
        const float v =
            values[index(c[0] + ((corner >> 2) & 1) * stride, c[1] + ((corner >> 1) & 1) * stride,
                         c[2] + (corner & 1) * stride)];
        (v < iso ? inside : outside) = true;
        near[corner] = std::abs(double(v) - iso) < margin;
        any_near = any_near || near[corner];
      }
      const bool crossed = inside && outside;
      if ((!crossed && !any_near) || stride == 1) {
        fill(c, stride);
        continue;
      }
      if (!crossed) fill(c, stride);  // the children left out keep these values
      const std::int64_t half = stride / 2;
      for (int q = 0; q < 8; ++q) {
        if (!crossed && !near[q]) continue;
        const std::array<std::int64_t, 3> child = {
            c[0] + ((q >> 2) & 1) * half, c[1] + ((q >> 1) & 1) * half, c[2] + (q & 1) * half};
        children.push_back(child);
        for (int r = 0; r < 8; ++r) {
          const std::int64_t s = index(child[0] + ((r >> 2) & 1) * half,
                                       child[1] + ((r >> 1) & 1) * half, child[2] + (r & 1) * half);
          if (!known[std::size_t(s)]) {
            known[std::size_t(s)] = 1;  // claimed here, so a shared sample is listed once
            corners_to_evaluate.push_back(s);
          }
        }
      }
    }
    if (stride == 1) break;
    // The children's corners: the next level's cells have all 8 evaluated.
    evaluate(f, view, values, corners_to_evaluate, options.batch);
    out.evaluations += std::int64_t(corners_to_evaluate.size());
    cells = std::move(children);
  }
  return out;
}

}  // namespace arapd::geometry
