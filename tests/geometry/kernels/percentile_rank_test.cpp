// percentile_rank: the nearest rank k = max(1, ceil(p n / 100)) with its 1e-9 guard against float
// noise in p n / 100.
#include "geometry/kernels/percentile_rank.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace arapd::geometry {
namespace {

TEST(PercentileRank, ZeroIsTheMinimumAndHundredTheMaximum) {
  for (std::int64_t n : {1, 2, 7, 1000, 6890}) {
    EXPECT_EQ(percentile_rank(0.0, n), 1) << n;
    EXPECT_EQ(percentile_rank(100.0, n), n) << n;
  }
}

TEST(PercentileRank, OneValueIsAlwaysRankOne) {
  for (double p : {0.0, 1e-12, 0.5, 50.0, 99.999, 100.0}) EXPECT_EQ(percentile_rank(p, 1), 1) << p;
}

TEST(PercentileRank, CeilingOfTheExactRank) {
  EXPECT_EQ(percentile_rank(10.0, 10), 1);    // ceil(1)
  EXPECT_EQ(percentile_rank(10.5, 10), 2);    // ceil(1.05)
  EXPECT_EQ(percentile_rank(50.0, 10), 5);    // ceil(5), no interpolation
  EXPECT_EQ(percentile_rank(50.0, 11), 6);    // ceil(5.5)
  EXPECT_EQ(percentile_rank(1e-6, 1000), 1);  // below 1: still the minimum
  EXPECT_EQ(percentile_rank(99.0, 7), 7);     // ceil(6.93)
}

TEST(PercentileRank, WholeRanksUpToFloatNoiseStayWhole) {
  EXPECT_EQ(percentile_rank(80.0, 6890), 5512);
  // In double, p n / 100 for p = 100 * 641 / 1001 is 641.0000000000001, and for
  // p = 100 * 77 / 6890 it is 77.00000000000001: without the guard k would be one more.
  EXPECT_EQ(percentile_rank(100.0 * 641 / 1001, 1001), 641);
  EXPECT_EQ(percentile_rank(100.0 * 77 / 6890, 6890), 77);
  // p = 100 k / n for every k: p n / 100 is k up to rounding, so the rank is k.
  for (std::int64_t n : {3, 7, 10, 1001, 6890}) {
    for (std::int64_t k = 1; k <= n; ++k) {
      const double p = 100.0 * static_cast<double>(k) / static_cast<double>(n);
      EXPECT_EQ(percentile_rank(p, n), k) << "p " << p << " n " << n;
    }
  }
  // A real excess beyond the guard moves to the next rank.
  EXPECT_EQ(percentile_rank(50.0 + 1e-6, 10), 6);
}

}  // namespace
}  // namespace arapd::geometry
