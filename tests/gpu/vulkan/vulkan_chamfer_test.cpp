// The Vulkan chamfer_hausdorff kernel (shaders/chamfer_hausdorff.comp via
// gpu/vulkan/vulkan_backend.h) against the cpu backend, on fresh random shape stacks of awkward
// sizes. Skipped with a message only where no Vulkan device exists at all (lavapipe counts).
//
// Tolerance: the shader finds each nearest neighbour by float32 squared distances (differences
// in float, then the sum of squares), the cpu backend in float32 too but re-evaluated in double.
// Both see the same float32 coordinates, so each per-point distance differs by float32 rounding
// of itself (plus near-ties between candidates, within the same rounding): a relative ~1e-7.
// Sums, means and maxima keep that relative error, so we allow
//   |vulkan - cpu| <= 2e-6 |cpu| + 1e-6 unit,   unit = the coordinate scale (L2 measures) or its
// square (squared measures), the absolute part covering values near 0.

#include "gpu/backend.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geometry/core/error.h"
#include "gpu/cpu/cpu_backend.h"
#if ARAPD_WITH_VULKAN
#include "gpu/point_grid.h"
#include "gpu/vulkan/vulkan_backend.h"
#include "gpu/vulkan_test.h"
#endif

namespace arapd::gpu {
namespace {

using geometry::ChamferHausdorff;
using geometry::ChamferMeasure;
using geometry::ShapePair;
using geometry::ShapeStackView;

constexpr double kScale = 3.0;  // coordinates in [-kScale, kScale] + an offset

struct Stack {
  std::vector<float> data;
  std::int64_t shapes = 0;
  std::int64_t points = 0;
  ShapeStackView view() const { return {data.data(), shapes, points}; }
};

// Shapes of `points` random points each; an offset per shape keeps coordinates away from 0, so
// the float32 differences are exercised with cancellation.
Stack random_stack(std::int64_t shapes, std::int64_t points, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-static_cast<float>(kScale), static_cast<float>(kScale));
  Stack s{std::vector<float>(static_cast<std::size_t>(3 * shapes * points)), shapes, points};
  for (std::int64_t k = 0; k < shapes; ++k) {
    const float offset = u(rng);
    for (std::int64_t i = 0; i < 3 * points; ++i) {
      s.data[static_cast<std::size_t>(3 * k * points + i)] = 5.0f + offset + u(rng);
    }
  }
  return s;
}

std::vector<ShapePair> random_pairs(std::int64_t count, std::int64_t sa, std::int64_t sb,
                                    std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<geometry::Index> a(0, static_cast<geometry::Index>(sa - 1));
  std::uniform_int_distribution<geometry::Index> b(0, static_cast<geometry::Index>(sb - 1));
  std::vector<ShapePair> pairs(static_cast<std::size_t>(count));
  for (ShapePair& p : pairs) p = {a(rng), b(rng)};
  return pairs;
}

double tolerance(double want, bool squared) {
  return 2e-6 * std::abs(want) + 1e-6 * (squared ? kScale * kScale : kScale);
}

void expect_near(const ChamferHausdorff& got, const ChamferHausdorff& want,
                 const std::string& what) {
  const auto check = [&](double g, double w, bool squared, const char* field) {
    EXPECT_NEAR(g, w, tolerance(w, squared)) << what << ": " << field;
  };
  check(got.mean_a_to_b, want.mean_a_to_b, false, "mean_a_to_b");
  check(got.mean_b_to_a, want.mean_b_to_a, false, "mean_b_to_a");
  check(got.mean_sq_a_to_b, want.mean_sq_a_to_b, true, "mean_sq_a_to_b");
  check(got.mean_sq_b_to_a, want.mean_sq_b_to_a, true, "mean_sq_b_to_a");
  check(got.hausdorff_a_to_b, want.hausdorff_a_to_b, false, "hausdorff_a_to_b");
  check(got.hausdorff_b_to_a, want.hausdorff_b_to_a, false, "hausdorff_b_to_a");
  check(got.chamfer, want.chamfer, false, "chamfer");
  check(got.chamfer_squared, want.chamfer_squared, true, "chamfer_squared");
  check(got.hausdorff, want.hausdorff, false, "hausdorff");
}

class VulkanChamfer : public testing::VulkanFixture {};

TEST_F(VulkanChamfer, MatchesCpuOnAwkwardSizes) {
  std::uint64_t seed = 1;
  const std::int64_t sizes[][2] = {{1, 1}, {1, 7}, {7, 1000}, {1000, 1001}, {1001, 1}};
  for (const auto& n : sizes) {
    const Stack A = random_stack(5, n[0], seed++);
    const Stack B = random_stack(4, n[1], seed++);
    for (std::int64_t count : {1, 7, 30}) {
      const auto pairs = random_pairs(count, A.shapes, B.shapes, seed++);
      const auto want = cpu_.chamfer_hausdorff(A.view(), B.view(), pairs);
      const auto got = vulkan_->chamfer_hausdorff(A.view(), B.view(), pairs);
      ASSERT_EQ(got.size(), want.size());
      for (std::size_t k = 0; k < got.size(); ++k) {
        expect_near(got[k], want[k],
                    std::to_string(n[0]) + " vs " + std::to_string(n[1]) + " points, pair " +
                        std::to_string(k) + " of " + std::to_string(count));
      }
    }
  }
}

TEST_F(VulkanChamfer, SetAgainstItselfIsZero) {
  const Stack A = random_stack(3, 1001, 42);
  const auto got = vulkan_->chamfer_hausdorff(A.view(), A.view(), {{0, 0}, {1, 1}, {2, 2}});
  for (const ChamferHausdorff& r : got) {
    EXPECT_EQ(r.chamfer, 0.0);
    EXPECT_EQ(r.chamfer_squared, 0.0);
    EXPECT_EQ(r.hausdorff, 0.0);
    EXPECT_EQ(r.mean_a_to_b, 0.0);
    EXPECT_EQ(r.mean_b_to_a, 0.0);
  }
  const geometry::RowMatrixXd m =
      vulkan_->chamfer_hausdorff(A.view(), A.view(), ChamferMeasure::kHausdorff);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(m(i, i), 0.0);
}

TEST_F(VulkanChamfer, AllPairsMatchPerPairAndCpu) {
  const std::int64_t sizes[][2] = {{7, 1001}, {1000, 1}};
  std::uint64_t seed = 100;
  for (const auto& n : sizes) {
    const Stack A = random_stack(5, n[0], seed++);
    const Stack B = random_stack(4, n[1], seed++);
    std::vector<ShapePair> pairs;
    for (geometry::Index a = 0; a < 5; ++a) {
      for (geometry::Index b = 0; b < 4; ++b) pairs.push_back({a, b});
    }
    const auto per_pair = vulkan_->chamfer_hausdorff(A.view(), B.view(), pairs);
    for (ChamferMeasure measure :
         {ChamferMeasure::kChamfer, ChamferMeasure::kChamferSquared, ChamferMeasure::kHausdorff}) {
      const bool squared = measure == ChamferMeasure::kChamferSquared;
      const geometry::RowMatrixXd got = vulkan_->chamfer_hausdorff(A.view(), B.view(), measure);
      const geometry::RowMatrixXd want = cpu_.chamfer_hausdorff(A.view(), B.view(), measure);
      ASSERT_EQ(got.rows(), 5);
      ASSERT_EQ(got.cols(), 4);
      ASSERT_EQ(want.rows(), 5);
      ASSERT_EQ(want.cols(), 4);
      for (const ShapePair& p : pairs) {
        // Same per-point minima, same host reduction: equal, not just close.
        EXPECT_EQ(got(p.a, p.b), geometry::chamfer_measure(
                                     per_pair[static_cast<std::size_t>(p.a * 4 + p.b)], measure));
        EXPECT_NEAR(got(p.a, p.b), want(p.a, p.b), tolerance(want(p.a, p.b), squared))
            << "(" << p.a << ", " << p.b << ")";
      }
    }
  }
}

// A collection against itself (same memory, the d_W matrix of one set): only a < b is computed;
// the matrix equals the full computation against a copy (other memory: every pair), is
// symmetric with a zero diagonal, and matches the cpu backend.
TEST_F(VulkanChamfer, AllPairsOfOneCollectionAreSymmetricWithZeroDiagonal) {
  const Stack A = random_stack(6, 517, 120);
  const Stack copy = A;
  for (ChamferMeasure measure :
       {ChamferMeasure::kChamfer, ChamferMeasure::kChamferSquared, ChamferMeasure::kHausdorff}) {
    const bool squared = measure == ChamferMeasure::kChamferSquared;
    const geometry::RowMatrixXd got = vulkan_->chamfer_hausdorff(A.view(), A.view(), measure);
    const geometry::RowMatrixXd full = vulkan_->chamfer_hausdorff(A.view(), copy.view(), measure);
    const geometry::RowMatrixXd want = cpu_.chamfer_hausdorff(A.view(), A.view(), measure);
    ASSERT_EQ(got.rows(), 6);
    ASSERT_EQ(got.cols(), 6);
    for (Eigen::Index a = 0; a < 6; ++a) {
      EXPECT_EQ(got(a, a), 0.0);
      EXPECT_EQ(full(a, a), 0.0);  // every point is its own nearest neighbour
      for (Eigen::Index b = 0; b < 6; ++b) {
        EXPECT_EQ(got(a, b), got(b, a));
        EXPECT_EQ(got(a, b), full(std::min(a, b), std::max(a, b))) << a << ", " << b;
        EXPECT_NEAR(got(a, b), want(a, b), tolerance(want(a, b), squared)) << a << ", " << b;
      }
    }
  }
}

#if ARAPD_WITH_VULKAN
// Pairs of one collection against itself read B's points (and grids) as A's, uploaded once:
// the same results as against a copy, with both methods.
TEST_F(VulkanChamfer, OneCollectionPairsEqualPairsAgainstACopy) {
  const Stack A = random_stack(5, 301, 130);
  const Stack copy = A;
  const std::vector<ShapePair> pairs{{0, 0}, {0, 4}, {4, 0}, {2, 3}, {3, 1}, {4, 4}};
  for (ChamferMethod method : {ChamferMethod::kBruteForce, ChamferMethod::kGrid}) {
    VulkanBackendOptions options;
    options.chamfer_method = method;
    VulkanBackend backend(options);
    const auto got = backend.chamfer_hausdorff(A.view(), A.view(), pairs);
    const auto want = backend.chamfer_hausdorff(A.view(), copy.view(), pairs);
    ASSERT_EQ(got.size(), pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      EXPECT_EQ(got[k].chamfer_squared, want[k].chamfer_squared) << k;
      EXPECT_EQ(got[k].hausdorff, want[k].hausdorff) << k;
      EXPECT_EQ(got[k].mean_a_to_b, want[k].mean_a_to_b) << k;
      EXPECT_EQ(got[k].mean_b_to_a, want[k].mean_b_to_a) << k;
    }
    EXPECT_EQ(got[0].chamfer, 0.0);
  }
}

TEST_F(VulkanChamfer, ChunkedDispatchesMatch) {
  VulkanBackendOptions options;
  options.max_chamfer_jobs_per_dispatch = 3;  // odd: a pair's two directions split across chunks
  VulkanBackend chunked(options);
  const Stack A = random_stack(4, 130, 7);
  const Stack B = random_stack(3, 257, 8);
  const auto pairs = random_pairs(11, 4, 3, 9);
  const auto whole = vulkan_->chamfer_hausdorff(A.view(), B.view(), pairs);
  const auto split = chunked.chamfer_hausdorff(A.view(), B.view(), pairs);
  ASSERT_EQ(split.size(), whole.size());
  for (std::size_t k = 0; k < whole.size(); ++k) {
    EXPECT_EQ(split[k].chamfer, whole[k].chamfer);
    EXPECT_EQ(split[k].chamfer_squared, whole[k].chamfer_squared);
    EXPECT_EQ(split[k].hausdorff, whole[k].hausdorff);
  }
  const geometry::RowMatrixXd m1 =
      vulkan_->chamfer_hausdorff(A.view(), B.view(), ChamferMeasure::kChamferSquared);
  const geometry::RowMatrixXd m2 =
      chunked.chamfer_hausdorff(A.view(), B.view(), ChamferMeasure::kChamferSquared);
  EXPECT_EQ(m1, m2);
}

// Both nearest-neighbour methods against the cpu backend, whichever one kAuto picks here, on
// random sets and on the grid's hard cases: a flat set, coincident points, clusters far apart.
TEST_F(VulkanChamfer, BothMethodsMatchCpu) {
  std::vector<Stack> cases = {random_stack(3, 1001, 21), random_stack(2, 7, 22)};
  Stack flat = random_stack(3, 500, 23);
  for (std::size_t i = 2; i < flat.data.size(); i += 3) flat.data[i] = 4.0f;
  cases.push_back(flat);
  Stack same{std::vector<float>(3 * 2 * 64, 1.5f), 2, 64};
  cases.push_back(same);
  Stack clusters = random_stack(2, 300, 24);
  for (std::size_t i = 0; i < clusters.data.size() / 2; ++i) clusters.data[i] *= 1e-3f;
  cases.push_back(clusters);
  for (ChamferMethod method : {ChamferMethod::kBruteForce, ChamferMethod::kGrid}) {
    VulkanBackendOptions options;
    options.chamfer_method = method;
    VulkanBackend backend(options);
    for (std::size_t c = 0; c < cases.size(); ++c) {
      const Stack& A = cases[c];
      const Stack& B = cases[(c + 1) % cases.size()];
      const auto pairs = random_pairs(6, A.shapes, B.shapes, 30 + c);
      const auto want = cpu_.chamfer_hausdorff(A.view(), B.view(), pairs);
      const auto got = backend.chamfer_hausdorff(A.view(), B.view(), pairs);
      ASSERT_EQ(got.size(), want.size());
      for (std::size_t k = 0; k < got.size(); ++k) {
        expect_near(got[k], want[k],
                    std::string(method == ChamferMethod::kGrid ? "grid" : "brute force") +
                        ", case " + std::to_string(c) + ", pair " + std::to_string(k));
      }
      const geometry::RowMatrixXd m =
          backend.chamfer_hausdorff(A.view(), A.view(), ChamferMeasure::kHausdorff);
      for (std::int64_t i = 0; i < A.shapes; ++i) EXPECT_EQ(m(i, i), 0.0);
    }
  }
}

// The grid method reads all points and all cells of a call through one texel view each: at
// exactly maxTexelBufferElements (forced low here) it runs and agrees with the unlimited
// backend; one texel less is an InputError naming both sizes and the limit.
TEST_F(VulkanChamfer, GridTexelLimitIsAnInputErrorNamingTheSizes) {
  const Stack A = random_stack(3, 100, 51);
  const Stack B = random_stack(2, 50, 52);
  const std::int64_t point_texels = A.shapes * A.points + B.shapes * B.points;
  const std::int64_t cell_texels = static_cast<std::int64_t>(
      build_point_grids(A.data.data(), A.shapes, A.points).cell_start.size() +
      build_point_grids(B.data.data(), B.shapes, B.points).cell_start.size());
  const std::int64_t needed = std::max(point_texels, cell_texels);
  const auto pairs = random_pairs(5, A.shapes, B.shapes, 53);
  VulkanBackendOptions options;
  options.chamfer_method = ChamferMethod::kGrid;
  VulkanBackend unlimited(options);
  const auto want = unlimited.chamfer_hausdorff(A.view(), B.view(), pairs);
  options.max_chamfer_texels = needed;
  VulkanBackend at_limit(options);
  const auto got = at_limit.chamfer_hausdorff(A.view(), B.view(), pairs);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].chamfer, want[k].chamfer);
    EXPECT_EQ(got[k].hausdorff, want[k].hausdorff);
  }
  options.max_chamfer_texels = needed - 1;
  VulkanBackend over(options);
  for (int form = 0; form < 2; ++form) {
    try {
      if (form == 0) {
        over.chamfer_hausdorff(A.view(), B.view(), pairs);
      } else {
        over.chamfer_hausdorff(A.view(), B.view(), ChamferMeasure::kChamfer);
      }
      ADD_FAILURE() << "no InputError at " << needed - 1 << " texels";
    } catch (const geometry::InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(std::to_string(point_texels) + " point texels"), std::string::npos)
          << what;
      EXPECT_NE(what.find(std::to_string(cell_texels) + " cell texels"), std::string::npos) << what;
      EXPECT_NE(what.find("maxTexelBufferElements of " + std::to_string(needed - 1)),
                std::string::npos)
          << what;
    }
  }
}
#endif

TEST_F(VulkanChamfer, SameErrorsAsCpu) {
  const Stack A = random_stack(2, 10, 1);
  const Stack B = random_stack(3, 12, 2);
  const ShapeStackView empty_b{B.data.data(), 3, 0};  // shapes of no points
  const ShapeStackView empty_a{A.data.data(), 2, 0};
  Stack bad = random_stack(2, 10, 3);
  bad.data[7] = std::numeric_limits<float>::quiet_NaN();
  for (Backend* backend : {static_cast<Backend*>(&cpu_), vulkan_.get()}) {
    SCOPED_TRACE(backend->name());
    // Empty sets.
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), empty_b, {{0, 0}}), geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(empty_a, B.view(), {{0, 0}}), geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), empty_b, ChamferMeasure::kChamfer),
                 geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(empty_a, B.view(), ChamferMeasure::kHausdorff),
                 geometry::InputError);
    // Pair indices out of range.
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), B.view(), {{2, 0}}), geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), B.view(), {{0, 3}}), geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), B.view(), {{-1, 0}}), geometry::InputError);
    // Non-finite coordinates.
    EXPECT_THROW(backend->chamfer_hausdorff(bad.view(), B.view(), {{0, 0}}), geometry::InputError);
    EXPECT_THROW(backend->chamfer_hausdorff(A.view(), bad.view(), ChamferMeasure::kChamfer),
                 geometry::InputError);
    // No pairs: nothing to do, no error.
    EXPECT_TRUE(backend->chamfer_hausdorff(A.view(), B.view(), std::vector<ShapePair>{}).empty());
  }
}

TEST_F(VulkanChamfer, RepeatedCallsReuseBuffers) {
  const Stack A = random_stack(4, 300, 11);
  const Stack B = random_stack(4, 301, 12);
  const auto pairs = random_pairs(10, 4, 4, 13);
  vulkan_->chamfer_hausdorff(A.view(), B.view(), pairs);
  const std::int64_t after_first = vulkan_->device_allocations();
  for (int i = 0; i < 3; ++i) vulkan_->chamfer_hausdorff(A.view(), B.view(), pairs);
  vulkan_->chamfer_hausdorff(A.view(), B.view(), random_pairs(5, 4, 4, 14));  // smaller: fits
  EXPECT_EQ(vulkan_->device_allocations(), after_first);
}

}  // namespace
}  // namespace arapd::gpu
