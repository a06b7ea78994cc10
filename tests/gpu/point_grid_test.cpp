// The uniform-grid nearest-neighbour search of gpu/point_grid.h (the reference of
// shaders/chamfer_grid.comp) against brute force, on sets that stress it: random boxes, flat and
// collinear sets (cells floored at 1/64 of the largest extent), coincident points, one point,
// clusters far apart (many empty shells), and queries far outside the grid.

#include "gpu/point_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace arapd::gpu {
namespace {

float brute_nearest_sq(const std::vector<float>& target, const float q[3]) {
  float best = std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i + 2 < target.size(); i += 3) {
    const float dx = q[0] - target[i], dy = q[1] - target[i + 1], dz = q[2] - target[i + 2];
    best = std::min(best, dx * dx + dy * dy + dz * dz);
  }
  return best;
}

// Every query's grid answer equals brute force's (same float32 squared distances; the two may
// only differ by the compiler's contraction of the same expression, hence the 1e-6 relative).
void expect_exact(const std::vector<float>& target, const std::vector<float>& queries,
                  const char* what) {
  const std::int64_t n = static_cast<std::int64_t>(target.size() / 3);
  const PointGrids grids = build_point_grids(target.data(), 1, n);
  ASSERT_EQ(grids.grids.size(), 1u);
  const PointGrid& g = grids.grids[0];
  EXPECT_GT(g.h, 0.0f) << what;
  for (int a = 0; a < 3; ++a) {
    EXPECT_GE(g.dims[a], 1u) << what;
    EXPECT_LE(g.dims[a], kMaxCellsPerAxis) << what;
  }
  // The cells are a partition: every point sorted into exactly one cell.
  EXPECT_EQ(grids.cell_start.back(), static_cast<std::uint32_t>(n)) << what;
  EXPECT_TRUE(std::is_sorted(grids.cell_start.begin(), grids.cell_start.end())) << what;
  for (std::size_t i = 0; i + 2 < queries.size(); i += 3) {
    const float want = brute_nearest_sq(target, &queries[i]);
    const float got = grid_nearest_sq(grids, 0, &queries[i]);
    ASSERT_NEAR(got, want, 1e-6f * want + 1e-30f) << what << ", query " << i / 3;
  }
}

std::vector<float> uniform(std::int64_t n, float lo, float hi, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(static_cast<std::size_t>(3 * n));
  for (float& x : v) x = u(rng);
  return v;
}

TEST(PointGrid, RandomBoxesMatchBruteForce) {
  std::mt19937 rng(1);
  for (std::int64_t n : {1, 7, 100, 1001, 6890}) {
    const std::vector<float> target = uniform(n, -1.0f, 2.0f, rng);
    expect_exact(target, uniform(500, -1.5f, 2.5f, rng), "box");
    expect_exact(target, target, "box, queries = targets");
  }
}

TEST(PointGrid, SurfaceSamplesMatchBruteForce) {
  // Points on a sphere (the shapes the method sees), queries on a slightly larger sphere.
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const auto sphere = [&](std::int64_t n, float r) {
    std::vector<float> v;
    for (std::int64_t i = 0; i < n; ++i) {
      float x = g(rng), y = g(rng), z = g(rng);
      const float s = r / std::sqrt(x * x + y * y + z * z);
      v.insert(v.end(), {5.0f + x * s, 5.0f + y * s, 5.0f + z * s});
    }
    return v;
  };
  expect_exact(sphere(2048, 1.0f), sphere(2048, 1.05f), "sphere");
}

TEST(PointGrid, DegenerateSetsMatchBruteForce) {
  std::mt19937 rng(3);
  std::vector<float> flat = uniform(1000, 0.0f, 1.0f, rng);
  for (std::size_t i = 2; i < flat.size(); i += 3) flat[i] = 0.25f;  // the plane z = 0.25
  expect_exact(flat, uniform(300, -0.5f, 1.5f, rng), "plane");
  std::vector<float> line = uniform(500, -3.0f, 3.0f, rng);
  for (std::size_t i = 0; i < line.size(); i += 3) line[i + 1] = line[i + 2] = 1.0f;
  expect_exact(line, uniform(300, -4.0f, 4.0f, rng), "line");
  const std::vector<float> same(3 * 50, 0.5f);  // 50 coincident points
  expect_exact(same, uniform(100, -1.0f, 2.0f, rng), "coincident");
  expect_exact({0.1f, 0.2f, 0.3f}, uniform(50, -10.0f, 10.0f, rng), "one point");
}

TEST(PointGrid, FarClustersAndFarQueriesMatchBruteForce) {
  std::mt19937 rng(4);
  std::vector<float> target = uniform(400, 0.0f, 0.01f, rng);  // two tight clusters 100 apart
  const std::vector<float> other = uniform(400, 100.0f, 100.01f, rng);
  target.insert(target.end(), other.begin(), other.end());
  expect_exact(target, uniform(300, -50.0f, 150.0f, rng), "clusters");
  expect_exact(target, {1e6f, -1e6f, 3e7f, -1e15f, 0.0f, 0.0f}, "far queries");
}

TEST(PointGrid, SeveralShapesKeepTheirOffsets) {
  std::mt19937 rng(5);
  const std::int64_t shapes = 3, n = 257;
  const std::vector<float> stack = uniform(shapes * n, -1.0f, 1.0f, rng);
  const PointGrids grids = build_point_grids(stack.data(), shapes, n);
  ASSERT_EQ(grids.grids.size(), 3u);
  const std::vector<float> queries = uniform(100, -1.2f, 1.2f, rng);
  for (std::int64_t s = 0; s < shapes; ++s) {
    EXPECT_EQ(grids.grids[s].point_offset, static_cast<std::uint32_t>(s * n));
    const std::vector<float> one(stack.begin() + 3 * s * n, stack.begin() + 3 * (s + 1) * n);
    for (std::size_t i = 0; i < queries.size(); i += 3) {
      const float want = brute_nearest_sq(one, &queries[i]);
      EXPECT_NEAR(grid_nearest_sq(grids, static_cast<std::size_t>(s), &queries[i]), want,
                  1e-6f * want);
    }
  }
  const std::vector<float> bad = {0.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f};
  EXPECT_THROW(build_point_grids(bad.data(), 1, 1), std::invalid_argument);
}

}  // namespace
}  // namespace arapd::gpu
