// Tests of learn/evaluation/correlation.h on known vectors.
#include "learn/evaluation/correlation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::learn {
namespace {

TEST(Correlation, PearsonAndSpearmanOnKnownVectors) {
  EXPECT_NEAR(pearson({1, 2, 3, 4, 5}, {3, 5, 7, 9, 11}), 1.0, 1e-15);
  EXPECT_NEAR(pearson({1, 2, 3, 4, 5}, {5, 4, 3, 2, 1}), -1.0, 1e-15);
  EXPECT_NEAR(pearson({1, 2, 3, 4}, {1, 3, 2, 4}), 0.8, 1e-15);
  // Spearman is Pearson of ranks: a monotone but non-linear relation gives 1.
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {1, 8, 27, 64, 1000}), 1.0, 1e-15);
  EXPECT_LT(pearson({1, 2, 3, 4, 5}, {1, 8, 27, 64, 1000}), 0.9);
  // Ties share the average rank: y ranks (1, 2, 3.5, 5, 3.5), rho = 8 / sqrt(10 * 9.5).
  EXPECT_EQ(average_ranks({5, 6, 7, 8, 7}), (std::vector<double>{1, 2, 3.5, 5, 3.5}));
  EXPECT_EQ(average_ranks({2, 2, 2}), (std::vector<double>{2, 2, 2}));
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {5, 6, 7, 8, 7}), 8.0 / std::sqrt(95.0), 1e-15);
  // Undefined cases are NaN, mismatched sizes an error.
  EXPECT_TRUE(std::isnan(pearson({1, 1, 1}, {1, 2, 3})));
  EXPECT_TRUE(std::isnan(spearman({4}, {2})));
  EXPECT_THROW(pearson({1, 2}, {1, 2, 3}), geometry::InputError);
}

}  // namespace
}  // namespace arapd::learn
