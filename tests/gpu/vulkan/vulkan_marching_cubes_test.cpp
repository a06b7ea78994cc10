// The Vulkan marching_cubes kernel (shaders/marching_cubes.comp via gpu/vulkan/vulkan_backend.h)
// against the cpu backend: F identical, V within kTol * spacing (the GPU computes the interpolation
// parameter t in float32, the CPU in double; the host maps (i, j, k, t) through the box in double).
// Skipped with a message only where no Vulkan device exists at all (lavapipe counts).

#include "gpu/backend.h"

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "geometry/core/error.h"
#include "geometry/core/scalar_grid.h"
#include "gpu/cpu/cpu_backend.h"
#include "gpu/vulkan_test.h"
#if ARAPD_WITH_VULKAN
#include "gpu/vulkan/vulkan_backend.h"
#endif

namespace arapd::gpu {
namespace {

using geometry::ScalarGrid;
using geometry::ScalarGridView;
using geometry::TriMesh;

constexpr double kTol = 1e-5;  // times the spacing along the axis

class VulkanMarchingCubes : public testing::VulkanFixture {
 protected:
  void expect_same_mesh(const TriMesh& a, const TriMesh& b, const geometry::GridBox& box,
                        const std::string& what) {
    ASSERT_EQ(a.V.rows(), b.V.rows()) << what;
    ASSERT_EQ(a.F.rows(), b.F.rows()) << what;
    EXPECT_TRUE(a.F == b.F) << what << ": triangles differ";
    double worst = 0;
    for (Eigen::Index v = 0; v < a.V.rows(); ++v) {
      for (int c = 0; c < 3; ++c) {
        ASSERT_TRUE(std::isfinite(a.V(v, c))) << what;
        worst = std::max(worst, std::abs(a.V(v, c) - b.V(v, c)) / box.spacing[c]);
      }
    }
    EXPECT_LE(worst, kTol) << what;
  }

  void expect_same(const ScalarGrid& g, float iso, const std::string& what) {
    const std::vector<ScalarGridView> grids{g.view()};
    const auto want = cpu_.marching_cubes(grids, iso);
    const auto got = vulkan_->marching_cubes(grids, iso);
    ASSERT_EQ(got.size(), 1u);
    expect_same_mesh(got[0], want[0], g.box, what);
  }
};

ScalarGrid sphere(int n, double radius) {
  geometry::GridBox box;
  box.origin = Eigen::RowVector3d(-1.0, -0.9, -1.1);
  box.spacing = Eigen::RowVector3d(2.0 / (n - 1), 1.8 / (n - 1), 2.2 / (n - 1));
  ScalarGrid g(n, n, n, box);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        g.at(i, j, k) = static_cast<float>(g.position(i, j, k).norm() - radius);
      }
  return g;
}

ScalarGrid noise(int nx, int ny, int nz, float iso, double exact_fraction, unsigned seed) {
  ScalarGrid g(nx, ny, nz);
  g.box.origin = Eigen::RowVector3d(0.5, -2.0, 3.0);
  g.box.spacing = Eigen::RowVector3d(0.1, 0.25, 1.5);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::uniform_real_distribution<double> pick(0.0, 1.0);
  for (float& x : g.values) x = pick(rng) < exact_fraction ? iso : u(rng);
  return g;
}

TEST_F(VulkanMarchingCubes, SphereSdf64) {
  expect_same(sphere(64, 0.7), 0.0f, "sphere 64^3");
  expect_same(sphere(64, 0.7), 0.1f, "sphere 64^3 iso 0.1");
}

TEST_F(VulkanMarchingCubes, NoiseWithExactIsoValues) {
  for (float iso : {0.0f, 0.25f}) {
    expect_same(noise(10, 10, 31, iso, 0.1, 7), iso, "noise 10x10x31");
    expect_same(noise(7, 13, 5, iso, 0.1, 8), iso, "noise 7x13x5");
  }
}

TEST_F(VulkanMarchingCubes, TinyAndDegenerateGrids) {
  expect_same(ScalarGrid(1, 1, 1, {}, -1.0f), 0.0f, "1x1x1");
  expect_same(ScalarGrid(0, 0, 0), 0.0f, "0x0x0");
  expect_same(noise(1, 9, 9, 0.0f, 0.0, 3), 0.0f, "1x9x9");
  expect_same(noise(9, 2, 1, 0.0f, 0.0, 4), 0.0f, "9x2x1");
  expect_same(ScalarGrid(4, 3, 5, {}, 1.0f), 0.0f, "all outside");
  expect_same(ScalarGrid(4, 3, 5, {}, -1.0f), 0.0f, "all inside");
  expect_same(ScalarGrid(4, 3, 5, {}, 0.0f), 0.0f, "all exactly iso");
}

TEST_F(VulkanMarchingCubes, AllCasesOf2x2x2) {
  for (int code = 0; code < 256; ++code) {
    ScalarGrid g(2, 2, 2);
    for (int c = 0; c < 8; ++c) {
      // inside corners -1 .. -0.3, outside corners 0.2 .. 0.9, with iso = 0 exactly on some.
      const bool in = (code >> c) & 1;
      g.at(c & 1, (c >> 1) & 1, (c >> 2) & 1) =
          in ? -1.0f + 0.1f * c : (c == 3 ? 0.0f : 0.2f + 0.1f * c);
    }
    expect_same(g, 0.0f, "2x2x2 case " + std::to_string(code));
  }
}

TEST_F(VulkanMarchingCubes, BatchedEqualsPerGrid) {
  const ScalarGrid a = noise(10, 10, 31, 0.0f, 0.1, 11);
  const ScalarGrid b(1, 1, 1);
  const ScalarGrid c = sphere(20, 0.5);
  const ScalarGrid d = noise(3, 4, 5, 0.0f, 0.0, 12);
  const std::vector<ScalarGridView> grids{a.view(), b.view(), c.view(), d.view()};
  const auto batched = vulkan_->marching_cubes(grids, 0.0f);
  const auto want = cpu_.marching_cubes(grids, 0.0f);
  ASSERT_EQ(batched.size(), grids.size());
  for (std::size_t s = 0; s < grids.size(); ++s) {
    const auto single = vulkan_->marching_cubes({grids[s]}, 0.0f);
    EXPECT_TRUE(single[0].F == batched[s].F) << s;
    EXPECT_TRUE(single[0].V == batched[s].V) << s;
    expect_same_mesh(batched[s], want[s], grids[s].box, "batched grid " + std::to_string(s));
  }
  EXPECT_TRUE(vulkan_->marching_cubes({}, 0.0f).empty());
}

// Items are 32-sample segments of a row: sizes around multiples of 32 along z cross the segment
// boundaries (a z-edge or cube whose upper end is the next segment's first sample).
TEST_F(VulkanMarchingCubes, RowSegmentBoundaries) {
  for (int nz : {2, 31, 32, 33, 64, 65, 97}) {
    for (float iso : {0.0f, 0.25f}) {
      expect_same(noise(4, 5, nz, iso, 0.1, 20 + nz), iso, "noise 4x5x" + std::to_string(nz));
    }
  }
}

// One submission set for grids of different sizes, with empty meshes among them: grids without
// cubes (skipped), and grids with cubes but no surface, at the start, middle and end.
TEST_F(VulkanMarchingCubes, BatchOfDifferentSizesAndEmptyGrids) {
  const ScalarGrid outside(6, 5, 40, {}, 1.0f);
  const ScalarGrid inside(3, 7, 2, {}, -1.0f);
  const ScalarGrid none(0, 0, 0);
  const ScalarGrid flat(1, 9, 9, {}, -1.0f);
  const ScalarGrid a = noise(7, 13, 5, 0.0f, 0.1, 31);
  const ScalarGrid b = sphere(37, 0.6);
  const ScalarGrid c = noise(2, 2, 70, 0.0f, 0.05, 32);
  const ScalarGrid d = noise(11, 3, 33, 0.0f, 0.0, 33);
  const std::vector<ScalarGridView> grids{outside.view(), a.view(),      none.view(),
                                          b.view(),       inside.view(), flat.view(),
                                          c.view(),       d.view(),      outside.view()};
  const auto got = vulkan_->marching_cubes(grids, 0.0f);
  const auto want = cpu_.marching_cubes(grids, 0.0f);
  ASSERT_EQ(got.size(), grids.size());
  for (std::size_t s = 0; s < grids.size(); ++s) {
    expect_same_mesh(got[s], want[s], grids[s].box, "batch grid " + std::to_string(s));
  }
  EXPECT_EQ(got[0].V.rows(), 0);
  EXPECT_EQ(got[4].F.rows(), 0);
  const std::vector<ScalarGridView> empty{outside.view(), none.view(), inside.view()};
  for (const TriMesh& m : vulkan_->marching_cubes(empty, 0.0f)) {
    EXPECT_EQ(m.V.rows(), 0);
    EXPECT_EQ(m.F.rows(), 0);
    EXPECT_EQ(m.V.cols(), 3);
    EXPECT_EQ(m.F.cols(), 3);
  }
}

// 520 x 520 x 2 has 270400 rows, so 270401 row records to scan: 265 scan tiles of 1024
// records, several per workgroup (lavapipe runs few, large workgroups) or one each.
TEST_F(VulkanMarchingCubes, CountsSpanManyScanTiles) {
  expect_same(noise(520, 520, 2, 0.0f, 0.05, 41), 0.0f, "noise 520x520x2");
}

#if ARAPD_WITH_VULKAN
// Every pass, the scan's included, in 3 workgroups whose invocations stride over all items and
// scan tiles, over a batch.
TEST_F(VulkanMarchingCubes, SmallDispatches) {
  VulkanBackendOptions options;
  options.max_marching_cubes_groups_per_dispatch = 3;
  VulkanBackend small(options);
  const ScalarGrid a = sphere(40, 0.7);
  const ScalarGrid b = noise(9, 17, 70, 0.25f, 0.1, 42);
  const ScalarGrid c = noise(300, 300, 2, 0.0f, 0.0, 43);
  const std::vector<ScalarGridView> grids{a.view(), b.view(), c.view()};
  for (float iso : {0.0f, 0.25f}) {
    const auto got = small.marching_cubes(grids, iso);
    const auto want = cpu_.marching_cubes(grids, iso);
    ASSERT_EQ(got.size(), grids.size());
    for (std::size_t s = 0; s < grids.size(); ++s) {
      expect_same_mesh(got[s], want[s], grids[s].box, "small dispatches grid " + std::to_string(s));
    }
  }
}

// The samples as the kernels may read them: in place (a single grid, nz % 4 == 0, 16-byte
// aligned: imported host memory on lavapipe), staged as they are (nz % 4 == 0 but misaligned,
// or import off), staged with rows padded to 4 (nz % 4 != 0); the same meshes every way, and a
// non-finite sample anywhere (first, last, in the padded rows' last texel) reported as the cpu
// backend reports it.
TEST_F(VulkanMarchingCubes, InPlaceAndStagedSamplesAgree) {
  VulkanBackendOptions staged_options;
  staged_options.import_host_memory = false;
  VulkanBackend staged(staged_options);
  const ScalarGrid a = noise(9, 10, 64, 0.0f, 0.1, 60);
  const ScalarGrid b = noise(7, 5, 30, 0.0f, 0.1, 61);
  std::vector<float> shifted(a.values.size() + 1);
  std::copy(a.values.begin(), a.values.end(), shifted.begin() + 1);
  ScalarGridView misaligned = a.view();
  misaligned.values = shifted.data() + 1;
  for (const ScalarGridView& g : {a.view(), b.view(), misaligned}) {
    const TriMesh want = cpu_.marching_cubes({g}, 0.0f)[0];
    expect_same_mesh(vulkan_->marching_cubes({g}, 0.0f)[0], want, g.box, "in place or staged");
    expect_same_mesh(staged.marching_cubes({g}, 0.0f)[0], want, g.box, "staged");
  }
  const std::vector<ScalarGridView> batch{a.view(), b.view(), misaligned};
  const auto want = cpu_.marching_cubes(batch, 0.0f);
  const auto got = vulkan_->marching_cubes(batch, 0.0f);
  for (std::size_t s = 0; s < batch.size(); ++s) {
    expect_same_mesh(got[s], want[s], batch[s].box, "batch grid " + std::to_string(s));
  }

  for (const ScalarGrid& base : {a, b}) {
    for (int where : {0, 1}) {
      ScalarGrid bad = base;
      bad.values[where == 0 ? 0 : bad.values.size() - 1] = std::nanf("");
      for (Backend* backend : {vulkan_.get(), static_cast<Backend*>(&staged)}) {
        try {
          backend->marching_cubes({bad.view()}, 0.0f);
          ADD_FAILURE() << "no throw";
        } catch (const geometry::InputError& e) {
          try {
            cpu_.marching_cubes({bad.view()}, 0.0f);
            ADD_FAILURE() << "cpu: no throw";
          } catch (const geometry::InputError& c) {
            EXPECT_STREQ(e.what(), c.what());
          }
        }
      }
    }
  }
}

// A texel-view limit small enough that a batch of grids goes in several batches of one to three
// grids (samples as rgba32f texels, work words as r32ui texels, the scan's 16384 words of
// per-workgroup sums included); a grid that fits no view is an InputError naming the limit; a
// non-finite sample in a later batch is reported as the cpu backend reports it.
TEST_F(VulkanMarchingCubes, TexelLimitSplitsBatches) {
  VulkanBackendOptions options;
  options.max_marching_cubes_texels = 24000;
  VulkanBackend small(options);
  std::vector<ScalarGrid> owned;
  for (int s = 0; s < 7; ++s) owned.push_back(noise(9 + s, 13, 33 + 9 * s, 0.0f, 0.1, 50 + s));
  owned.push_back(sphere(21, 0.6));
  std::vector<ScalarGridView> grids;
  for (const ScalarGrid& g : owned) grids.push_back(g.view());
  const auto got = small.marching_cubes(grids, 0.0f);
  const auto want = cpu_.marching_cubes(grids, 0.0f);
  ASSERT_EQ(got.size(), grids.size());
  for (std::size_t s = 0; s < grids.size(); ++s) {
    expect_same_mesh(got[s], want[s], grids[s].box,
                     "texel-limited batch grid " + std::to_string(s));
  }

  owned.back().at(3, 4, 5) = std::nanf("");
  grids.back() = owned.back().view();
  try {
    small.marching_cubes(grids, 0.0f);
    ADD_FAILURE() << "no throw";
  } catch (const geometry::InputError& e) {
    try {
      cpu_.marching_cubes(grids, 0.0f);
      ADD_FAILURE() << "cpu: no throw";
    } catch (const geometry::InputError& c) {
      EXPECT_STREQ(e.what(), c.what());
    }
  }

  const ScalarGrid big = sphere(48, 0.6);  // 48 * 48 * 64 samples: 36864 rgba32f texels
  try {
    small.marching_cubes({big.view()}, 0.0f);
    ADD_FAILURE() << "no throw";
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("maxTexelBufferElements of 24000"), std::string::npos)
        << e.what();
  }
}

#endif

TEST_F(VulkanMarchingCubes, RepeatedCallsReuseBuffers) {
  const ScalarGrid g = sphere(24, 0.6);
  vulkan_->marching_cubes({g.view()}, 0.0f);
  const std::int64_t before = vulkan_->device_allocations();
  vulkan_->marching_cubes({g.view()}, 0.0f);
  EXPECT_EQ(vulkan_->device_allocations(), before);
}

TEST_F(VulkanMarchingCubes, NonFiniteSampleIsInputError) {
  for (float bad : {std::nanf(""), INFINITY, -INFINITY}) {
    ScalarGrid g = noise(5, 6, 7, 0.0f, 0.0, 5);
    g.at(2, 3, 4) = bad;
    const ScalarGrid ok(3, 3, 3);
    const std::vector<ScalarGridView> grids{ok.view(), g.view()};
    EXPECT_THROW(cpu_.marching_cubes(grids, 0.0f), geometry::InputError);
    try {
      vulkan_->marching_cubes(grids, 0.0f);
      ADD_FAILURE() << "no throw";
    } catch (const geometry::InputError& e) {
      try {
        cpu_.marching_cubes(grids, 0.0f);
      } catch (const geometry::InputError& c) {
        EXPECT_STREQ(e.what(), c.what());
      }
    }
  }
  const ScalarGrid g(3, 3, 3);
  EXPECT_THROW(vulkan_->marching_cubes({g.view()}, std::nanf("")), geometry::InputError);
}

}  // namespace
}  // namespace arapd::gpu
