// The Vulkan percentile kernel (shaders/percentile.comp via gpu/vulkan/vulkan_backend.h) against
// the cpu backend, bit for bit, on fresh random rows of awkward sizes with ties, +-inf, NaN and
// -0/+0. Skipped with a message only where no Vulkan device exists at all (lavapipe counts).

#include "gpu/backend.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "geometry/core/error.h"
#include "gpu/cpu/cpu_backend.h"
#if ARAPD_WITH_VULKAN
#include "gpu/vulkan/vulkan_backend.h"
#include "gpu/vulkan_test.h"
#endif

namespace arapd::gpu {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

std::uint32_t bits(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

float from_bits(std::uint32_t u) {
  float x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

// Rows mixing continuous values, heavy ties (small integers), +-inf, NaNs of several payloads and
// signs, and both zeros. `special_rate` in [0, 1] is the share of special values.
std::vector<float> awkward_rows(std::int64_t rows, std::int64_t cols, std::uint64_t seed,
                                double special_rate = 0.15) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::uniform_real_distribution<double> coin(0.0, 1.0);
  std::uniform_int_distribution<int> kind(0, 7);
  const float specials[] = {kInf,
                            -kInf,
                            std::numeric_limits<float>::quiet_NaN(),
                            from_bits(0xffc00001u),  // negative NaN with a payload
                            from_bits(0x7f800001u),  // signalling-pattern NaN
                            0.0f,
                            -0.0f,
                            std::numeric_limits<float>::denorm_min()};
  std::vector<float> v(static_cast<std::size_t>(rows * cols));
  for (float& x : v) {
    const double c = coin(rng);
    if (c < special_rate) {
      x = specials[kind(rng)];
    } else if (c < special_rate + 0.3) {
      x = std::round(u(rng));  // ties
    } else {
      x = u(rng);
    }
  }
  return v;
}

class VulkanPercentile : public testing::VulkanFixture {
 protected:
  // Expects the Vulkan result to equal the cpu one bit for bit.
  void expect_same(const std::vector<float>& v, std::int64_t rows, std::int64_t cols, double p,
                   Backend* backend = nullptr) {
    if (backend == nullptr) backend = vulkan_.get();
    std::vector<float> want(rows), got(rows, from_bits(0xdeadbeefu));
    cpu_.percentile(v.data(), rows, cols, p, want.data());
    backend->percentile(v.data(), rows, cols, p, got.data());
    int shown = 0;
    for (std::int64_t r = 0; r < rows; ++r) {
      if (bits(want[r]) != bits(got[r]) && shown++ < 3) {
        ADD_FAILURE() << rows << " x " << cols << ", p = " << p << ": row " << r << " vulkan "
                      << got[r] << " (0x" << std::hex << bits(got[r]) << ") cpu " << want[r]
                      << " (0x" << bits(want[r]) << std::dec << ")";
      }
    }
  }
};

TEST_F(VulkanPercentile, MatchesCpuOnAwkwardSizes) {
  std::uint64_t seed = 1;
  for (std::int64_t rows : {1, 7, 1003}) {
    for (std::int64_t cols : {1, 7, 1000, 1001, 6890, 8192}) {
      const auto v = awkward_rows(rows, cols, seed++);
      for (double p : {0.0, 50.0, 80.0, 100.0}) expect_same(v, rows, cols, p);
    }
  }
}

TEST_F(VulkanPercentile, MatchesCpuOnOddPercentiles) {
  const auto v = awkward_rows(37, 6890, 99);
  for (double p : {0.01, 1e-7, 12.5, 33.333, 99.99, 100.0 - 1e-9}) expect_same(v, 37, 6890, p);
}

TEST_F(VulkanPercentile, LongerRowsThanTheBriefAsks) {
  const auto v = awkward_rows(3, 50001, 5);
  for (double p : {0.0, 50.0, 80.0, 100.0}) expect_same(v, 3, 50001, p);
}

TEST_F(VulkanPercentile, SpecialRows) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<std::vector<float>> rows = {
      {0.0f, -0.0f, 0.0f},                         // -0 before +0
      {-0.0f, -0.0f, 0.0f, 0.0f},                  //
      {nan, nan, nan},                             // all NaN -> NaN
      {from_bits(0xffc00001u), 1.0f, kInf},        // NaN after +inf
      {-kInf, kInf, -kInf, kInf, 2.0f},            //
      {5.0f, 5.0f, 5.0f, 5.0f, 5.0f, 5.0f, 5.0f},  // all tied
      {std::numeric_limits<float>::denorm_min(), -std::numeric_limits<float>::denorm_min(), 0.0f,
       -0.0f},
      {std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest(), 0.0f},
  };
  for (const auto& row : rows) {
    const auto cols = static_cast<std::int64_t>(row.size());
    for (double p : {0.0, 20.0, 50.0, 60.0, 80.0, 100.0}) expect_same(row, 1, cols, p);
  }
  // Mostly-NaN rows: the result is NaN exactly when k lands in the NaN tail.
  const auto v = awkward_rows(50, 1001, 7, 0.9);
  for (double p : {0.0, 50.0, 80.0, 100.0}) expect_same(v, 50, 1001, p);
}

TEST_F(VulkanPercentile, SameErrorsAsCpu) {
  std::vector<float> v(10, 1.0f), out(10);
  EXPECT_THROW(vulkan_->percentile(v.data(), 1, 10, -1.0, out.data()), geometry::InputError);
  EXPECT_THROW(vulkan_->percentile(v.data(), 1, 10, 100.5, out.data()), geometry::InputError);
  EXPECT_THROW(vulkan_->percentile(v.data(), 1, 10, std::nan(""), out.data()),
               geometry::InputError);
  EXPECT_THROW(vulkan_->percentile(v.data(), 2, 0, 50.0, out.data()), geometry::InputError);
  EXPECT_NO_THROW(vulkan_->percentile(v.data(), 0, 10, 50.0, out.data()));
}

TEST_F(VulkanPercentile, RepeatedCallsReuseBuffers) {
  const auto v = awkward_rows(100, 1001, 3);
  std::vector<float> out(100);
  vulkan_->percentile(v.data(), 100, 1001, 50.0, out.data());
  const std::int64_t after_first = vulkan_->device_allocations();
  // readback, device out (absent where the readback memory is device-local: lavapipe), and
  // unless the input is read in place (imported host memory, not pooled: lavapipe) upload and
  // device in (absent where the upload memory is device-local)
  EXPECT_GE(after_first, 1);
  EXPECT_LE(after_first, 4);
  for (int i = 0; i < 5; ++i) vulkan_->percentile(v.data(), 100, 1001, 80.0, out.data());
  vulkan_->percentile(v.data(), 50, 1001, 80.0, out.data());  // smaller: fits the same buffers
  EXPECT_EQ(vulkan_->device_allocations(), after_first);
  expect_same(v, 50, 1001, 80.0);
  EXPECT_EQ(vulkan_->device_allocations(), after_first);
}

// What the sample-bracketed kernel makes risky: row lengths around its thresholds (1, 7, the
// short-row limit 1536, 8193), heavy ties at the rank (a window too full for the candidate lists,
// so the exact fallback runs), all-NaN rows, and p = 0 / 100.
TEST_F(VulkanPercentile, TiesNanAndThresholdLengths) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::uint64_t seed = 500;
  for (std::int64_t cols : {1, 7, 8, 1535, 1536, 1537, 2049, 8193}) {
    std::mt19937_64 rng(seed++);
    std::uniform_int_distribution<int> small(0, 3);
    const std::int64_t rows = 6;
    std::vector<float> v(static_cast<std::size_t>(rows * cols));
    for (std::int64_t c = 0; c < cols; ++c) {
      v[0 * cols + c] = static_cast<float>(small(rng));             // four values, many ties
      v[1 * cols + c] = 5.0f;                                       // one value
      v[2 * cols + c] = c % 3 == 0 ? from_bits(0xffc00001u) : nan;  // all NaN
      v[3 * cols + c] = c % 2 == 0 ? -0.0f : 0.0f;                  // zeros of both signs
      v[4 * cols + c] = c % 5 == 0 ? nan : static_cast<float>(small(rng)) - 1.5f;
      v[5 * cols + c] = c % 7 == 0 ? -kInf : (c % 7 == 1 ? kInf : std::ldexp(1.0f, -140));
    }
    for (double p : {0.0, 1e-6, 25.0, 50.0, 80.0, 99.9, 100.0}) expect_same(v, rows, cols, p);
  }
}

// Rows whose strided sample misrepresents the row, so the sample's window misses the rank (or
// holds too many values) and the kernel must take its exact fallback. White-box: the positions
// mirror shaders/percentile.comp (1024 samples at floor(j * cols / 1024)).
TEST_F(VulkanPercentile, RowsTheSampleMisrepresents) {
  const std::int64_t cols = 6890, rows = 4;
  std::vector<float> v = awkward_rows(rows, cols, 77, 0.0);
  for (std::int64_t j = 0; j < 1024; ++j) {
    const std::int64_t c = j * cols / 1024;
    v[0 * cols + c] = 1e30f;                           // sample above everything else
    v[1 * cols + c] = -1e30f;                          // sample below everything else
    v[2 * cols + c] = j % 2 == 0 ? -1e30f : 1e30f;     // sample split at the extremes
    v[3 * cols + c] = static_cast<float>(j % 4) + 10;  // sample of four tied values
  }
  for (double p : {0.0, 10.0, 50.0, 80.0, 90.0, 100.0}) expect_same(v, rows, cols, p);
}

// One call mixing rows that take the exact fallback (the sample patterns above, on every 7th
// row, cycling through the four) with rows that do not: the fallback is a second dispatch over
// the flagged rows only, so it must write exactly those rows and leave the others' results as
// the first dispatch wrote them. Chunked too (5 rows a dispatch: chunks with no, one and
// several flagged rows, at offsets other than 0 within the chunk).
TEST_F(VulkanPercentile, FallbackRowsMixedWithNormalRowsInOneCall) {
  const std::int64_t cols = 6890, rows = 64;
  std::vector<float> v = awkward_rows(rows, cols, 91, 0.05);
  for (std::int64_t r = 3; r < rows; r += 7) {
    const std::int64_t pattern = (r / 7) % 4;
    for (std::int64_t j = 0; j < 1024; ++j) {
      float& x = v[r * cols + j * cols / 1024];
      if (pattern == 0) x = 1e30f;
      if (pattern == 1) x = -1e30f;
      if (pattern == 2) x = j % 2 == 0 ? -1e30f : 1e30f;
      if (pattern == 3) x = static_cast<float>(j % 4) + 10;
    }
  }
  for (double p : {0.0, 20.0, 50.0, 80.0, 100.0}) expect_same(v, rows, cols, p);
#if ARAPD_WITH_VULKAN
  VulkanBackendOptions options;
  options.max_rows_per_dispatch = 5;
  VulkanBackend chunked(options);
  for (double p : {20.0, 80.0}) expect_same(v, rows, cols, p, &chunked);
#endif
}

// A cluster of m keys around the rank (consecutive float bit patterns, pairs of ties, or one
// value m times), the rest of the row far below or above it: the kernel's bucket steps then
// reach a bucket holding exactly the cluster, so m sweeps the count at which the last
// candidates are ranked against each other in one step (kFinal = 32 in
// shaders/percentile.comp), and the rank sits at the cluster's first, middle and last key.
TEST_F(VulkanPercentile, ClustersAtTheRankAroundTheOneStepThreshold) {
  const std::int64_t cols = 6890;
  const std::int64_t rank = 3444;  // 0-based, p = 50
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<float> below(1.0f, 1.4f), above(1.6f, 2.0f);
  std::vector<float> v;
  std::int64_t rows = 0;
  for (std::int64_t m : {1, 2, 3, 16, 31, 32, 33, 34, 63, 64, 65, 100, 300}) {
    for (std::int64_t off : {std::int64_t{0}, m / 2, m - 1}) {
      for (int ties = 0; ties < 3; ++ties) {
        std::vector<float> row;
        for (std::int64_t i = 0; i < rank - off; ++i) row.push_back(below(rng));
        for (std::int64_t i = 0; i < m; ++i) {
          const std::int64_t step = ties == 0 ? i : (ties == 1 ? i / 2 : 0);
          row.push_back(from_bits(bits(1.5f) + static_cast<std::uint32_t>(step)));
        }
        while (static_cast<std::int64_t>(row.size()) < cols) row.push_back(above(rng));
        std::shuffle(row.begin(), row.end(), rng);
        v.insert(v.end(), row.begin(), row.end());
        ++rows;
      }
    }
  }
  expect_same(v, rows, cols, 50.0);
  // The same rows at other ranks: the cluster then lies outside the kept bucket.
  for (double p : {49.0, 51.0}) expect_same(v, rows, cols, p);
}

// Many rows of the benchmark's distribution at many percentiles: windows just missing the rank
// are rare per row, so they need volume to show up.
TEST_F(VulkanPercentile, ManyRowsManyPercentiles) {
  const std::int64_t rows = 500, cols = 6890;
  std::mt19937 rng(4);
  std::lognormal_distribution<float> dist(-5.f, 1.f);
  std::vector<float> v(static_cast<std::size_t>(rows * cols));
  for (float& x : v) x = dist(rng);
  for (double p : {0.0, 0.5, 5.0, 20.0, 50.0, 80.0, 95.0, 99.5, 100.0}) {
    expect_same(v, rows, cols, p);
  }
}

#if ARAPD_WITH_VULKAN
TEST_F(VulkanPercentile, ChunkedDispatchesMatch) {
  VulkanBackendOptions options;
  options.max_rows_per_dispatch = 3;
  VulkanBackend chunked(options);
  const auto v = awkward_rows(17, 1001, 11);
  for (double p : {0.0, 50.0, 100.0}) expect_same(v, 17, 1001, p, &chunked);
}

// Where the device imports host memory (lavapipe), the kernel reads the caller's array in place:
// rows then start at any 4-byte address, so each chunk's binding starts at an aligned address
// before its first row (0-3 words before it with 16-byte alignment). Arrays at every word offset
// from a 64-byte boundary, chunked so that the chunks start at varying offsets, with fallback
// rows among them; the same through the staging path (import off), which must agree.
TEST_F(VulkanPercentile, InputAtAnyOffsetInPlaceAndStaged) {
  const std::int64_t rows = 23, cols = 4099;  // 16396-byte rows: chunk starts cycle mod 16
  std::vector<float> v = awkward_rows(rows, cols, 123, 0.05);
  for (std::int64_t j = 0; j < 1024; ++j) {  // two fallback rows (RowsTheSampleMisrepresents)
    v[5 * cols + j * cols / 1024] = 1e30f;
    v[13 * cols + j * cols / 1024] = -1e30f;
  }
  std::vector<float> storage(v.size() + 64);
  for (bool in_place : {true, false}) {
    VulkanBackendOptions options;
    options.import_host_memory = in_place;
    options.max_rows_per_dispatch = 3;
    VulkanBackend chunked(options);
    options.max_rows_per_dispatch = 0;
    VulkanBackend whole(options);
    const auto base = reinterpret_cast<std::uintptr_t>(storage.data());
    const std::size_t first = (64 - base % 64) % 64 / sizeof(float);  // at a 64-byte boundary
    for (std::size_t shift = 0; shift < 8; ++shift) {
      float* at = storage.data() + first + shift;
      std::copy(v.begin(), v.end(), at);
      const std::vector<float> view(at, at + v.size());
      for (double p : {0.0, 50.0, 80.0, 100.0}) {
        std::vector<float> want(rows), got(rows), got_whole(rows);
        cpu_.percentile(view.data(), rows, cols, p, want.data());
        chunked.percentile(at, rows, cols, p, got.data());
        whole.percentile(at, rows, cols, p, got_whole.data());
        for (std::int64_t r = 0; r < rows; ++r) {
          ASSERT_EQ(bits(want[r]), bits(got[r]))
              << "in place " << in_place << ", shift " << shift << ", p " << p << ", row " << r;
          ASSERT_EQ(bits(want[r]), bits(got_whole[r]))
              << "in place " << in_place << ", shift " << shift << ", p " << p << ", row " << r;
        }
      }
    }
  }
}

// maxTexelBufferElements bounds the input view, so rows per dispatch too: forced low, the rows go
// in chunks of a few rows (in place and staged); a row longer than the view takes throws.
TEST_F(VulkanPercentile, TexelLimitChunksTheRows) {
  const std::int64_t rows = 40, cols = 6890;  // 1723 texels a row (+1 where it straddles)
  std::vector<float> v = awkward_rows(rows, cols, 321, 0.05);
  for (std::int64_t j = 0; j < 1024; ++j) v[9 * cols + j * cols / 1024] = -1e30f;  // fallback
  for (bool in_place : {true, false}) {
    VulkanBackendOptions options;
    options.import_host_memory = in_place;
    for (std::int64_t texels : {1724, 3500, 9000}) {  // 1, 2 and 5 rows a dispatch
      options.max_percentile_texels = texels;
      VulkanBackend limited(options);
      for (double p : {0.0, 50.0, 80.0, 100.0}) expect_same(v, rows, cols, p, &limited);
    }
    options.max_percentile_texels = 1000;
    VulkanBackend too_small(options);
    std::vector<float> out(rows);
    EXPECT_THROW(too_small.percentile(v.data(), rows, cols, 50.0, out.data()),
                 geometry::InputError);
  }
}

TEST_F(VulkanPercentile, StagedInputReusesBuffers) {
  VulkanBackendOptions options;
  options.import_host_memory = false;
  VulkanBackend staged(options);
  const auto v = awkward_rows(100, 1001, 3);
  std::vector<float> out(100);
  staged.percentile(v.data(), 100, 1001, 50.0, out.data());
  const std::int64_t after_first = staged.device_allocations();
  EXPECT_GE(after_first, 2);  // upload and readback at least
  EXPECT_LE(after_first, 4);
  for (double p : {0.0, 50.0, 80.0, 100.0}) expect_same(v, 100, 1001, p, &staged);
  expect_same(v, 50, 1001, 80.0, &staged);
  EXPECT_EQ(staged.device_allocations(), after_first);
}
#endif

// The size of the GPU target (2000 x 6890, p = 80), timed on whatever device this is.
// The benchmark size (2000 x 6890, Stage III at SMPL scale), for correctness only: timings
// belong to arapd-bench, not to tests.
TEST_F(VulkanPercentile, BenchmarkSize2000x6890) {
  const std::int64_t rows = 2000, cols = 6890;
  const auto v = awkward_rows(rows, cols, 2026, 0.0);
  expect_same(v, rows, cols, 80.0);
}

}  // namespace
}  // namespace arapd::gpu
