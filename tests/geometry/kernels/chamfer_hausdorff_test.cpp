// Tests of chamfer_hausdorff: identities, symmetry, translation, brute-force agreement on awkward
// sizes, the pair-list and all-pairs forms, and input errors.
#include "geometry/kernels/chamfer_hausdorff.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

MatrixX3f random_cloud(Eigen::Index n, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<float> g;
  MatrixX3f p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) p(i, d) = float(scale) * g(rng);
  }
  return p;
}

MatrixX3f deformed_sphere(Eigen::Index n, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  MatrixX3d p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    p.row(i) = Eigen::RowVector3d(g(rng), g(rng), g(rng)).normalized();
  }
  return testing::smooth_deform(p, rng, 0.3, 5, false).cast<float>();
}

MatrixX3d to_double(const MatrixX3f& p) {
  return p.cast<double>();
}

// Every field within a relative tolerance of the brute-force double reference.
void expect_matches(const ChamferHausdorff& r, const ChamferHausdorff& e, double rel = 1e-6) {
  auto near = [&](double a, double b, const char* name) {
    EXPECT_NEAR(a, b, rel * std::max(1.0, std::abs(b))) << name;
  };
  near(r.mean_a_to_b, e.mean_a_to_b, "mean_a_to_b");
  near(r.mean_b_to_a, e.mean_b_to_a, "mean_b_to_a");
  near(r.mean_sq_a_to_b, e.mean_sq_a_to_b, "mean_sq_a_to_b");
  near(r.mean_sq_b_to_a, e.mean_sq_b_to_a, "mean_sq_b_to_a");
  near(r.hausdorff_a_to_b, e.hausdorff_a_to_b, "hausdorff_a_to_b");
  near(r.hausdorff_b_to_a, e.hausdorff_b_to_a, "hausdorff_b_to_a");
  near(r.chamfer, e.chamfer, "chamfer");
  near(r.chamfer_squared, e.chamfer_squared, "chamfer_squared");
  near(r.hausdorff, e.hausdorff, "hausdorff");
}

TEST(ChamferHausdorff, SetAgainstItselfIsZero) {
  std::mt19937_64 rng(1);
  for (Eigen::Index n : {1, 7, 1500}) {
    const MatrixX3f a = random_cloud(n, rng);
    const ChamferHausdorff r = chamfer_hausdorff(a, a);
    EXPECT_EQ(r.chamfer, 0.0) << n;
    EXPECT_EQ(r.chamfer_squared, 0.0) << n;
    EXPECT_EQ(r.hausdorff, 0.0) << n;
  }
}

TEST(ChamferHausdorff, FarTranslationGivesTranslationLength) {
  // When the copy is far away, every nearest neighbour lies across the gap, and the farthest
  // such distance is |t| up to the set's diameter over |t|; for t large it tends to |t|.
  std::mt19937_64 rng(2);
  const MatrixX3f a = random_cloud(500, rng, 0.01);
  const Eigen::RowVector3f t(300.0f, -400.0f, 1200.0f);  // |t| = 1300
  MatrixX3f b = a;
  b.rowwise() += t;
  const ChamferHausdorff r = chamfer_hausdorff(a, b);
  const double len = double(t.norm());
  // Distances between points of diameter ~0.1 sets 1300 apart differ from |t| by <= 0.1.
  EXPECT_NEAR(r.hausdorff, len, 0.1);
  EXPECT_NEAR(r.hausdorff_a_to_b, len, 0.1);
  EXPECT_NEAR(r.mean_a_to_b, len, 0.1);
  EXPECT_NEAR(r.chamfer, 2 * len, 0.2);
  expect_matches(r, chamfer_hausdorff_reference(to_double(a), to_double(b)));
}

TEST(ChamferHausdorff, TranslatedCopyOfOnePointIsExact) {
  MatrixX3f a(1, 3);
  a << 1.0f, 2.0f, 3.0f;
  MatrixX3f b = a;
  b.rowwise() += Eigen::RowVector3f(3.0f, 4.0f, 0.0f);
  const ChamferHausdorff r = chamfer_hausdorff(a, b);
  EXPECT_DOUBLE_EQ(r.hausdorff, 5.0);
  EXPECT_DOUBLE_EQ(r.chamfer, 10.0);
  EXPECT_DOUBLE_EQ(r.chamfer_squared, 50.0);
}

TEST(ChamferHausdorff, Symmetric) {
  std::mt19937_64 rng(3);
  const MatrixX3f a = random_cloud(300, rng), b = random_cloud(77, rng);
  const ChamferHausdorff ab = chamfer_hausdorff(a, b), ba = chamfer_hausdorff(b, a);
  EXPECT_DOUBLE_EQ(ab.chamfer, ba.chamfer);
  EXPECT_DOUBLE_EQ(ab.chamfer_squared, ba.chamfer_squared);
  EXPECT_DOUBLE_EQ(ab.hausdorff, ba.hausdorff);
  EXPECT_DOUBLE_EQ(ab.mean_a_to_b, ba.mean_b_to_a);
  EXPECT_DOUBLE_EQ(ab.hausdorff_a_to_b, ba.hausdorff_b_to_a);
}

TEST(ChamferHausdorff, MatchesBruteForceOnAwkwardSizes) {
  std::mt19937_64 rng(4);
  const std::vector<std::pair<Eigen::Index, Eigen::Index>> sizes = {
      {1, 1}, {1, 7}, {7, 1}, {7, 7}, {1000, 1}, {1, 1000}, {1003, 1237}, {2048, 31}, {9000, 8191}};
  for (const auto& [n, m] : sizes) {
    const MatrixX3f a = random_cloud(n, rng), b = deformed_sphere(m, rng);
    SCOPED_TRACE(::testing::Message() << n << " x " << m);
    expect_matches(chamfer_hausdorff(a, b),
                   chamfer_hausdorff_reference(to_double(a), to_double(b)));
  }
}

// Points at 2^-i along a line (and a copy off it): each midpoint split of the KD-tree cuts one
// point off, so the tree is ~200 levels deep, far more than a balanced tree's; the traversal's
// pending-node buffer must follow the depth (issue 17 sized it from the tree, not a constant).
TEST(ChamferHausdorff, DeepTreeOfExponentiallySpacedPointsMatchesBruteForce) {
  MatrixX3f a(220, 3), b(150, 3);
  for (Eigen::Index i = 0; i < a.rows(); ++i) a.row(i) << std::ldexp(1.0f, -int(i % 110)), 0, 0;
  for (Eigen::Index i = 0; i < b.rows(); ++i)
    b.row(i) << std::ldexp(1.0f, -int(i)), std::ldexp(1.0f, -int(i) - 3), 0;
  for (int leaf : {1, 8, 64}) {
    SCOPED_TRACE(::testing::Message() << "leaf " << leaf);
    ChamferHausdorffOptions o;
    o.leaf_size = leaf;
    expect_matches(chamfer_hausdorff(a, b, o),
                   chamfer_hausdorff_reference(to_double(a), to_double(b)));
  }
}

TEST(ChamferHausdorff, LeafSizeAndThreadsDoNotChangeTheResult) {
  std::mt19937_64 rng(5);
  const MatrixX3f a = deformed_sphere(3000, rng), b = deformed_sphere(2500, rng);
  const ChamferHausdorff e = chamfer_hausdorff_reference(to_double(a), to_double(b));
  for (int leaf : {1, 4, 32}) {
    for (int threads : {1, 2}) {
      ChamferHausdorffOptions o;
      o.leaf_size = leaf;
      o.num_threads = threads;
      expect_matches(chamfer_hausdorff(a, b, o), e);
    }
  }
}

TEST(ChamferHausdorff, PairListMatchesSinglePairs) {
  std::mt19937_64 rng(6);
  const Eigen::Index n = 257;
  std::vector<float> stack_a(3 * n * 4), stack_b(3 * n * 3);
  std::vector<MatrixX3f> va, vb;
  for (int s = 0; s < 4; ++s) {
    va.push_back(deformed_sphere(n, rng));
    std::copy_n(va.back().data(), 3 * n, stack_a.data() + 3 * n * s);
  }
  for (int s = 0; s < 3; ++s) {
    vb.push_back(deformed_sphere(n, rng));
    std::copy_n(vb.back().data(), 3 * n, stack_b.data() + 3 * n * s);
  }
  const ShapeStackView A{stack_a.data(), 4, n}, B{stack_b.data(), 3, n};
  const std::vector<ShapePair> pairs = {{0, 0}, {3, 2}, {1, 1}, {3, 0}, {0, 0}};
  const auto from_stack = chamfer_hausdorff(A, B, pairs);
  const auto from_vector = chamfer_hausdorff(va, vb, pairs);
  ASSERT_EQ(from_stack.size(), pairs.size());
  ASSERT_EQ(from_vector.size(), pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const ChamferHausdorff one = chamfer_hausdorff(va[pairs[k].a], vb[pairs[k].b]);
    EXPECT_DOUBLE_EQ(from_stack[k].chamfer, one.chamfer);
    EXPECT_DOUBLE_EQ(from_vector[k].chamfer_squared, one.chamfer_squared);
    EXPECT_DOUBLE_EQ(from_stack[k].hausdorff, one.hausdorff);
    expect_matches(from_vector[k], chamfer_hausdorff_reference(to_double(va[pairs[k].a]),
                                                               to_double(vb[pairs[k].b])));
  }
}

TEST(ChamferHausdorff, CostMatrixEntriesEqualSinglePairs) {
  std::mt19937_64 rng(7);
  // Variable-size sets on the vector form, equal-size sets on the stack form.
  std::vector<MatrixX3f> va, vb;
  for (Eigen::Index n : {1, 7, 1100, 64, 300}) va.push_back(deformed_sphere(n, rng));
  for (Eigen::Index n : {5, 1024, 2}) vb.push_back(deformed_sphere(n, rng));
  for (ChamferMeasure m :
       {ChamferMeasure::kChamfer, ChamferMeasure::kChamferSquared, ChamferMeasure::kHausdorff}) {
    const RowMatrixXd C = chamfer_hausdorff(va, vb, m);
    ASSERT_EQ(C.rows(), 5);
    ASSERT_EQ(C.cols(), 3);
    for (int a = 0; a < 5; ++a) {
      for (int b = 0; b < 3; ++b) {
        const ChamferHausdorff r = chamfer_hausdorff(va[a], vb[b]);
        const double want = m == ChamferMeasure::kChamfer          ? r.chamfer
                            : m == ChamferMeasure::kChamferSquared ? r.chamfer_squared
                                                                   : r.hausdorff;
        // Equal up to the order of the double sums: a matrix orders the points inside each
        // leaf of a set it queries many times, a single pair does not (kOrderLeaf, issue 17).
        EXPECT_NEAR(C(a, b), want, 1e-13 * want) << a << "," << b;
      }
    }
  }
  // Stack form, and the precomputed solver reused for two query collections.
  const Eigen::Index n = 129;
  std::vector<float> stack(3 * n * 6);
  std::vector<MatrixX3f> shapes;
  for (int s = 0; s < 6; ++s) {
    shapes.push_back(deformed_sphere(n, rng));
    std::copy_n(shapes.back().data(), 3 * n, stack.data() + 3 * n * s);
  }
  const ShapeStackView all{stack.data(), 6, n};
  ChamferHausdorffSolver solver;
  solver.precompute(all);
  EXPECT_EQ(solver.num_shapes(), 6);
  const RowMatrixXd C = solver.solve(all, ChamferMeasure::kChamferSquared);
  const RowMatrixXd H =
      solver.solve(ShapeStackView{stack.data() + 3 * n, 2, n}, ChamferMeasure::kHausdorff);
  for (int a = 0; a < 6; ++a) {
    EXPECT_EQ(C(a, a), 0.0);
    for (int b = 0; b < 6; ++b) {
      EXPECT_DOUBLE_EQ(C(a, b), C(b, a));
      const ChamferHausdorff e =
          chamfer_hausdorff_reference(to_double(shapes[a]), to_double(shapes[b]));
      EXPECT_NEAR(C(a, b), e.chamfer_squared, 1e-6 * e.chamfer_squared);
      if (a >= 1 && a <= 2) {
        EXPECT_NEAR(H(a - 1, b), e.hausdorff, 1e-6 * e.hausdorff);
      }
    }
  }
}

TEST(ChamferHausdorff, EmptySetThrows) {
  const MatrixX3f empty(0, 3);
  MatrixX3f one(1, 3);
  one << 0.0f, 0.0f, 0.0f;
  EXPECT_THROW(chamfer_hausdorff(empty, one), InputError);
  EXPECT_THROW(chamfer_hausdorff(one, empty), InputError);
  EXPECT_THROW(chamfer_hausdorff_reference(MatrixX3d(0, 3), MatrixX3d::Zero(2, 3)), InputError);
  const std::vector<MatrixX3f> with_empty = {one, empty};
  EXPECT_THROW(chamfer_hausdorff(with_empty, {one}, ChamferMeasure::kChamfer), InputError);
  const float p[3] = {0, 0, 0};
  EXPECT_THROW(chamfer_hausdorff(ShapeStackView{p, 1, 0}, ShapeStackView{p, 1, 1},
                                 ChamferMeasure::kHausdorff),
               InputError);
}

TEST(ChamferHausdorff, BadPairsAndNonFiniteThrow) {
  MatrixX3f one(1, 3);
  one << 0.0f, 0.0f, 0.0f;
  EXPECT_THROW(chamfer_hausdorff(std::vector<MatrixX3f>{one}, std::vector<MatrixX3f>{one},
                                 std::vector<ShapePair>{{0, 1}}),
               InputError);
  MatrixX3f nan = one;
  nan(0, 1) = std::nanf("");
  EXPECT_THROW(chamfer_hausdorff(nan, one), InputError);
  EXPECT_THROW(chamfer_hausdorff(one, nan), InputError);
}

}  // namespace
}  // namespace arapd::geometry
