// Tests of learn/evaluation/metrics.h on known inputs: d_W against the best permutation and a
// translated copy, d_n against the Hausdorff reference, e_t on shapes of the body model itself.
#include "learn/evaluation/metrics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

#include "geometry/body/body_family.h"
#include "geometry/core/error.h"
#include "gpu/make_backend.h"

namespace arapd::learn {
namespace {
using geometry::Index;
using geometry::MatrixX3d;

// S random shapes of n points; shape s lies in a unit cube centred spacing * s along x, so with a
// large spacing every shape is far from all others but itself.
std::vector<MatrixX3d> random_shapes(int S, int n, double spacing, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<MatrixX3d> shapes;
  for (int s = 0; s < S; ++s) {
    MatrixX3d V(n, 3);
    for (int i = 0; i < n; ++i) V.row(i) << spacing * s + u(rng), u(rng), u(rng);
    shapes.push_back(V);
  }
  return shapes;
}

std::unique_ptr<gpu::Backend> cpu_backend() {
  return gpu::make_backend(gpu::BackendKind::kCpu);
}

double reference_chamfer(const MatrixX3d& a, const MatrixX3d& b) {
  return geometry::chamfer_hausdorff_reference(a, b).chamfer;
}

TEST(Metrics, WassersteinOfASetWithItselfIsZeroAndOfATranslatedCopyTheTranslationsChamfer) {
  auto backend = cpu_backend();
  const auto shapes = random_shapes(5, 40, 10.0, 1);
  const geometry::ShapeStack A = to_shape_stack(shapes);
  const WassersteinResult self = wasserstein_distance(*backend, A.view(), A.view());
  EXPECT_NEAR(self.distance, 0.0, 1e-12);
  ASSERT_EQ(self.cost.rows(), 5);
  ASSERT_EQ(self.cost.cols(), 5);

  // Shapes are 10 apart and the translation is 0.05: the identity plan is optimal, so d_W is
  // the mean of the per-shape Chamfer distances to the translated copy.
  std::vector<MatrixX3d> moved = shapes;
  for (auto& V : moved) V.rowwise() += Eigen::RowVector3d(0.03, -0.04, 0.0);
  const geometry::ShapeStack B = to_shape_stack(moved);
  double expected = 0;
  for (std::size_t s = 0; s < shapes.size(); ++s)
    expected += reference_chamfer(shapes[s], moved[s]) / shapes.size();
  const WassersteinResult w = wasserstein_distance(*backend, A.view(), B.view());
  EXPECT_NEAR(w.distance, expected, 1e-6 * expected);
  EXPECT_GT(w.distance, 0.0);
  for (Index s = 0; s < 5; ++s) EXPECT_EQ(w.closest[s], s);

  // Sizes may differ: every shape twice on one side is still the same distribution.
  std::vector<MatrixX3d> twice = shapes;
  twice.insert(twice.end(), shapes.begin(), shapes.end());
  const geometry::ShapeStack C = to_shape_stack(twice);
  EXPECT_NEAR(wasserstein_distance(*backend, A.view(), C.view()).distance, 0.0, 1e-12);
  EXPECT_NEAR(wasserstein_distance(*backend, C.view(), A.view()).distance, 0.0, 1e-12);
  EXPECT_THROW(wasserstein_distance(*backend, A.view(), geometry::ShapeStack().view()),
               geometry::InputError);
}

TEST(Metrics, WassersteinEqualsTheBestPermutationOnAFourByFourProblem) {
  auto backend = cpu_backend();
  // Overlapping shapes (spacing 0.3), so the optimal matching is not obvious.
  const auto a = random_shapes(4, 25, 0.3, 2);
  const auto b = random_shapes(4, 31, 0.3, 3);
  const geometry::ShapeStack A = to_shape_stack(a);
  // Different point counts per side: the backend's all-pairs kernel needs a stack per side only.
  const geometry::ShapeStack B = to_shape_stack(b);
  const WassersteinResult w = wasserstein_distance(*backend, A.view(), B.view());
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const double c =
          reference_chamfer(a[i].cast<float>().cast<double>(), b[j].cast<float>().cast<double>());
      EXPECT_NEAR(w.cost(i, j), c, 1e-5 * c);
    }
  std::vector<int> p = {0, 1, 2, 3};
  double best = std::numeric_limits<double>::infinity();
  do {
    double cost = 0;
    for (int i = 0; i < 4; ++i) cost += w.cost(i, p[i]) / 4.0;
    best = std::min(best, cost);
  } while (std::next_permutation(p.begin(), p.end()));
  EXPECT_NEAR(w.distance, best, 1e-12);
  EXPECT_NEAR(wasserstein_distance(w.cost), best, 1e-12);
}

TEST(Metrics, NearestShapeHausdorffIsZeroForTheTrainingShapesThemselves) {
  auto backend = cpu_backend();
  const auto shapes = random_shapes(6, 30, 0.2, 4);
  const geometry::ShapeStack T = to_shape_stack(shapes);
  const std::vector<Index> closest = wasserstein_distance(*backend, T.view(), T.view()).closest;
  std::vector<Index> identity(6);
  std::iota(identity.begin(), identity.end(), 0);
  EXPECT_EQ(closest, identity);
  for (double d : nearest_shape_hausdorff(*backend, T.view(), T.view(), closest)) EXPECT_EQ(d, 0.0);
  // Against another shape: the symmetric Hausdorff distance of the reference.
  const std::vector<double> d =
      nearest_shape_hausdorff(*backend, T.view(), T.view(), {1, 0, 0, 0, 0, 0});
  const double expected =
      geometry::chamfer_hausdorff_reference(shapes[0].cast<float>().cast<double>(),
                                            shapes[1].cast<float>().cast<double>())
          .hausdorff;
  EXPECT_NEAR(d[0], expected, 1e-6 * expected);
  EXPECT_THROW(nearest_shape_hausdorff(*backend, T.view(), T.view(), {0}), geometry::InputError);
  EXPECT_THROW(nearest_shape_hausdorff(*backend, T.view(), T.view(), {0, 0, 0, 0, 0, 9}),
               geometry::InputError);
}

// Paper appendix "Parametric Fitting": shapes made by the body model are fitted back exactly.
TEST(Metrics, TemplateFitErrorIsZeroOnShapesOfTheBodyModelItself) {
  geometry::BodyFamilyOptions options;
  options.count = 4;
  options.vertices = 200;
  options.seed = 5;
  geometry::BodyModel model;
  const geometry::ShapeCollection data = geometry::make_body_family(options, &model);
  std::vector<MatrixX3d> shapes;
  std::vector<Eigen::VectorXd> own, other;
  for (std::int64_t s = 0; s < 3; ++s) {
    shapes.push_back(data.shapes.shape(s).cast<double>());
    own.push_back(data.params.row(s).transpose().cast<double>());
    other.push_back(data.params.row(3).transpose().cast<double>());
  }
  auto backend = cpu_backend();
  std::vector<geometry::BodyFit> fits;
  const std::vector<double> e_t = template_fit_errors(*backend, model, shapes, own, {}, 0, &fits);
  ASSERT_EQ(e_t.size(), 3u);
  ASSERT_EQ(fits.size(), 3u);
  // float32 rounding of the stored shapes and parameters (metres).
  for (double e : e_t) EXPECT_LT(e, 1e-5);
  // From another shape's parameters the fit ends between the two: the paper's balanced
  // regularizer (fit term = regularization term) pulls it towards the start, so e_t is about
  // half the starting shape's distance here, not 0.
  const std::vector<double> from_other = template_fit_errors(*backend, model, shapes, other);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    const MatrixX3d start = geometry::pose_body_params(model, other[s]);
    const double start_error = geometry::chamfer_hausdorff_reference(shapes[s], start).hausdorff;
    EXPECT_LT(from_other[s], 0.7 * start_error) << s;
    EXPECT_GT(from_other[s], 0.0) << s;
  }
  EXPECT_THROW(template_fit_errors(*backend, model, shapes, {own[0]}), geometry::InputError);
}

}  // namespace
}  // namespace arapd::learn
