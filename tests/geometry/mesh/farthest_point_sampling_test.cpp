// Tests of farthest_point_sampling: distinct indices, cluster coverage, the farthest-point
// property, determinism, float input, and input errors.
#include "geometry/mesh/farthest_point_sampling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

MatrixX3d clusters(int k, int per_cluster, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  MatrixX3d P(k * per_cluster, 3);
  for (int c = 0; c < k; ++c) {
    const Eigen::RowVector3d centre(10.0 * g(rng), 10.0 * g(rng), 10.0 * g(rng));
    for (int i = 0; i < per_cluster; ++i) {
      P.row(c * per_cluster + i) = centre + 0.01 * Eigen::RowVector3d(g(rng), g(rng), g(rng));
    }
  }
  // Shuffle rows so clusters are not contiguous index ranges.
  std::vector<int> perm(P.rows());
  for (int i = 0; i < int(P.rows()); ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  MatrixX3d Q(P.rows(), 3);
  for (int i = 0; i < int(P.rows()); ++i) Q.row(i) = P.row(perm[i]);
  return Q;
}

TEST(FarthestPointSampling, DistinctIndices) {
  std::mt19937_64 rng(1);
  for (int n : {1, 7, 1500}) {
    MatrixX3d P = MatrixX3d::Random(n, 3);
    const std::vector<Index> s = farthest_point_sampling(P, n);
    ASSERT_EQ(int(s.size()), n);
    EXPECT_EQ(int(std::set<Index>(s.begin(), s.end()).size()), n);
  }
  // Repeated points: still distinct indices.
  const MatrixX3d same = MatrixX3d::Ones(10, 3);
  const std::vector<Index> s = farthest_point_sampling(same, 10, {3, 0});
  EXPECT_EQ(std::set<Index>(s.begin(), s.end()).size(), 10u);
  EXPECT_EQ(s[0], 3);
}

TEST(FarthestPointSampling, FirstKPicksHitEveryCluster) {
  std::mt19937_64 rng(2);
  for (int k : {2, 5, 12}) {
    const int per = 40;
    const MatrixX3d P = clusters(k, per, rng);
    for (std::uint64_t seed = 0; seed < 5; ++seed) {
      const std::vector<Index> s = farthest_point_sampling(P, k, {-1, seed});
      // Points of one cluster are within 0.1 of each other; clusters are ~10 apart.
      for (int a = 0; a < k; ++a) {
        for (int b = a + 1; b < k; ++b) {
          EXPECT_GT((P.row(s[a]) - P.row(s[b])).norm(), 0.5) << "k " << k << " seed " << seed;
        }
      }
    }
  }
}

TEST(FarthestPointSampling, EachPickIsFarthestFromThePrevious) {
  std::mt19937_64 rng(3);
  const MatrixX3d P = MatrixX3d::Random(300, 3);
  const std::vector<Index> s = farthest_point_sampling(P, 40, {17, 0});
  ASSERT_EQ(s[0], 17);
  for (std::size_t t = 1; t < s.size(); ++t) {
    // Brute force: distance of every point to the chosen prefix, and the largest one.
    double best = -1;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      double d = std::numeric_limits<double>::infinity();
      for (std::size_t u = 0; u < t; ++u) d = std::min(d, (P.row(i) - P.row(s[u])).squaredNorm());
      best = std::max(best, d);
    }
    double got = std::numeric_limits<double>::infinity();
    for (std::size_t u = 0; u < t; ++u) {
      got = std::min(got, (P.row(s[t]) - P.row(s[u])).squaredNorm());
    }
    EXPECT_DOUBLE_EQ(got, best) << t;
  }
}

TEST(FarthestPointSampling, DeterministicAndThreadIndependent) {
  std::mt19937_64 rng(4);
  const MatrixX3d P = MatrixX3d::Random(60000, 3);  // above the parallel threshold
  const std::vector<Index> a = farthest_point_sampling(P, 50, {-1, 99});
  const std::vector<Index> b = farthest_point_sampling(P, 50, {-1, 99});
  EXPECT_EQ(a, b);
  const std::vector<Index> c = farthest_point_sampling(P, 50, {-1, 100});
  EXPECT_NE(a, c);
  // Same answer as the float32 overload on float-exact coordinates.
  const MatrixX3f Pf = P.cast<float>();
  const MatrixX3d Pd = Pf.cast<double>();
  EXPECT_EQ(farthest_point_sampling(Pf, 50, {5, 0}), farthest_point_sampling(Pd, 50, {5, 0}));
}

TEST(FarthestPointSampling, BadInputThrows) {
  const MatrixX3d P = MatrixX3d::Random(5, 3);
  EXPECT_THROW(farthest_point_sampling(P, 6), InputError);
  EXPECT_THROW(farthest_point_sampling(P, -1), InputError);
  EXPECT_THROW(farthest_point_sampling(P, 2, {5, 0}), InputError);
  EXPECT_TRUE(farthest_point_sampling(P, 0).empty());
  EXPECT_TRUE(farthest_point_sampling(MatrixX3d(0, 3), 0).empty());
  MatrixX3d nan = P;
  nan(2, 1) = std::nan("");
  EXPECT_THROW(farthest_point_sampling(nan, 2), InputError);
}

}  // namespace
}  // namespace arapd::geometry
