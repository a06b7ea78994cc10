// Tests of percentile against sorting (numpy.sort order: NaN last) on random rows with ties,
// NaN, +-inf, signed zeros and awkward sizes.
#include "geometry/kernels/percentile.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// Reference: stable sort with NaN after +inf and -0 before +0, then the nearest rank.
float reference(std::vector<float> row, double p) {
  std::sort(row.begin(), row.end(), [](float a, float b) {
    if (std::isnan(a)) return false;
    if (std::isnan(b)) return true;
    if (a == b) return std::signbit(a) && !std::signbit(b);
    return a < b;
  });
  const std::int64_t n = static_cast<std::int64_t>(row.size());
  std::int64_t k = static_cast<std::int64_t>(std::ceil(p * n / 100.0 - 1e-9));
  k = std::clamp<std::int64_t>(k, 1, n);
  return row[k - 1];
}

bool same(float a, float b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return a == b && std::signbit(a) == std::signbit(b);
}

enum class Kind { kUniform, kTies, kSpecial, kWide, kConstant };

std::vector<float> make_row(std::mt19937& rng, std::int64_t n, Kind kind) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> small(0, 5);
  std::uniform_int_distribution<int> pick(0, 9);
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<float> row(n);
  for (auto& x : row) {
    switch (kind) {
      case Kind::kUniform:
        x = u(rng);
        break;
      case Kind::kTies:
        x = static_cast<float>(small(rng)) * 0.25f;
        break;
      case Kind::kSpecial: {
        const int c = pick(rng);
        x = c == 0   ? nan
            : c == 1 ? -nan
            : c == 2 ? inf
            : c == 3 ? -inf
            : c == 4 ? -0.f
            : c == 5 ? 0.f
                     : u(rng);
        break;
      }
      case Kind::kWide:
        x = std::ldexp(u(rng), small(rng) * 20 - 50);
        break;
      case Kind::kConstant:
        x = 3.5f;
        break;
    }
  }
  return row;
}

TEST(Percentile, MatchesSortOnRandomRows) {
  std::mt19937 rng(11);
  for (std::int64_t n : {1, 2, 3, 7, 64, 65, 100, 1000, 6890}) {
    for (Kind kind : {Kind::kUniform, Kind::kTies, Kind::kSpecial, Kind::kWide, Kind::kConstant}) {
      const std::int64_t rows = 9;
      std::vector<float> values;
      std::vector<std::vector<float>> each;
      for (std::int64_t r = 0; r < rows; ++r) {
        each.push_back(make_row(rng, n, kind));
        values.insert(values.end(), each.back().begin(), each.back().end());
      }
      for (double p : {0.0, 1.0, 33.3, 50.0, 80.0, 99.9, 100.0}) {
        std::vector<float> out(rows);
        percentile(values.data(), rows, n, p, out.data());
        for (std::int64_t r = 0; r < rows; ++r) {
          const float want = reference(each[r], p);
          EXPECT_TRUE(same(out[r], want)) << "n " << n << " kind " << static_cast<int>(kind)
                                          << " p " << p << " got " << out[r] << " want " << want;
        }
      }
    }
  }
}

TEST(Percentile, NearestRankDefinition) {
  const std::vector<float> row = {5, 1, 4, 2, 3, 10, 9, 8, 7, 6};  // n = 10
  const Eigen::Map<const Eigen::Matrix<float, 1, 10>> m(row.data());
  const auto at = [&](double p) {
    return percentile(m, p)(0);
  };
  EXPECT_EQ(at(0), 1.f);     // p = 0: the minimum
  EXPECT_EQ(at(10), 1.f);    // ceil(1) = 1st
  EXPECT_EQ(at(10.5), 2.f);  // ceil(1.05) = 2nd
  EXPECT_EQ(at(50), 5.f);    // ceil(5) = 5th, no interpolation
  EXPECT_EQ(at(80), 8.f);
  EXPECT_EQ(at(100), 10.f);
  // 80th percentile of n = 6890: rank 5512 exactly, not 5513 from rounding of 0.8 * 6890
  std::vector<float> big(6890);
  for (int i = 0; i < 6890; ++i) big[i] = static_cast<float>(6889 - i);
  float out;
  percentile(big.data(), 1, 6890, 80.0, &out);
  EXPECT_EQ(out, 5511.f);
}

TEST(Percentile, NanOnlyInTheTail) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> row = {nan, 1, 2, nan};  // sorted: 1 2 nan nan
  float out;
  percentile(row.data(), 1, 4, 50, &out);
  EXPECT_EQ(out, 2.f);
  percentile(row.data(), 1, 4, 51, &out);
  EXPECT_TRUE(std::isnan(out));
  percentile(row.data(), 1, 4, 0, &out);
  EXPECT_EQ(out, 1.f);
}

TEST(Percentile, RejectsBadInput) {
  const std::vector<float> row = {1, 2};
  float out;
  EXPECT_THROW(percentile(row.data(), 1, 2, -1, &out), InputError);
  EXPECT_THROW(percentile(row.data(), 1, 2, 100.5, &out), InputError);
  EXPECT_THROW(percentile(row.data(), 1, 2, std::nan(""), &out), InputError);
  EXPECT_THROW(percentile(row.data(), 1, 0, 50, &out), InputError);
  EXPECT_NO_THROW(percentile(row.data(), 0, 0, 50, &out));
}

}  // namespace
}  // namespace arapd::geometry
