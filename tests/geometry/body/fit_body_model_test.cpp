// Tests of the body-model fit behind metric e_t, on the real built-in families (animal at 600
// vertices; human at 1500 when the CMU clip is installed): a shape fitted from its own
// parameters stays put; a shape is recovered to well under a millimetre from a perturbed start or
// from another shape's parameters; a global shift is absorbed by the translation; balanced lambda
// satisfies the paper's balance and never fits worse than the start; bumps that no body can make
// leave a residual of their size, while an exact body shape leaves none; bad inputs name what is
// wrong.
#include "geometry/body/fit_body_model.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <ostream>
#include <random>
#include <string>
#include <utility>

#include "geometry/body/body_family.h"
#include "geometry/core/error.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/mesh/closest_point.h"

namespace arapd::geometry {

void PrintTo(FamilyKind f, std::ostream* os) {
  *os << (f == FamilyKind::kHuman ? "human" : "animal");
}

namespace {

constexpr const char* kClip = "/usr/share/assimp/models/BVH/01_01.bvh";

#define REQUIRE_CLIP_FOR(family)                                               \
  if ((family) == FamilyKind::kHuman && !std::filesystem::exists(kClip)) {     \
    GTEST_SKIP() << kClip << " is missing (Debian package assimp-testmodels)"; \
  }

struct Family {
  BodyModel model;
  ShapeCollection collection;

  MatrixX3d shape(std::int64_t s) const { return collection.shapes.shape(s).cast<double>(); }
  Eigen::VectorXd params(std::int64_t s) const {
    return collection.params.row(s).cast<double>().transpose();
  }
};

// One family per kind, built once per test program: 6 motion shapes.
const Family& family(FamilyKind f) {
  static std::map<FamilyKind, Family> cache;
  auto it = cache.find(f);
  if (it == cache.end()) {
    BodyFamilyOptions o;
    o.family = f;
    o.vertices = f == FamilyKind::kHuman ? 1500 : 600;
    o.count = 6;
    o.seed = 3;
    o.test_fraction = 0;
    Family fam;
    fam.collection = make_body_family(o, &fam.model);
    it = cache.emplace(f, std::move(fam)).first;
  }
  return it->second;
}

double max_vertex_error(const MatrixX3d& A, const MatrixX3d& B) {
  return (A - B).rowwise().norm().maxCoeff();
}

// p plus Gaussian noise of `sigma` per entry (radians for rotations, units of beta for beta).
Eigen::VectorXd perturbed(const Eigen::VectorXd& p, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Eigen::VectorXd q = p;
  for (Eigen::Index k = 0; k < q.size(); ++k) q(k) += noise(rng);
  return q;
}

class FitBodyModel : public ::testing::TestWithParam<FamilyKind> {};

TEST_P(FitBodyModel, ParameterCountMatchesParamsNpy) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  EXPECT_EQ(num_body_params(fam.model), fam.collection.params.cols());
  EXPECT_EQ(num_body_params(fam.model),
            3 * fam.model.skeleton.num_joints() + fam.model.num_shape_parameters());
  // pose_body_params reproduces the stored shapes (they were computed from these float32
  // parameters), to float32 rounding of coordinates of about a metre.
  for (std::int64_t s = 0; s < fam.collection.shapes.num_shapes; ++s) {
    EXPECT_LT(max_vertex_error(pose_body_params(fam.model, fam.params(s)), fam.shape(s)), 1e-6)
        << "shape " << s;
  }
}

TEST_P(FitBodyModel, OwnParametersStayPut) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const Eigen::VectorXd p = fam.params(1);
  const BodyFit fit = fit_body_model(fam.model, fam.shape(1), p);  // balanced lambda
  EXPECT_LT(fit.fit_term, 1e-10);
  EXPECT_LT(max_vertex_error(fit.vertices, fam.shape(1)), 1e-6);
  EXPECT_LT((fit.params - p).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(fit.translation.norm(), 1e-6);
  // The first fit (lambda = 1) barely moves, so there is no balance to strike: lambda stays.
  EXPECT_EQ(fit.lambda, 1.0);
  EXPECT_LE(fit.iterations, 30);
}

TEST_P(FitBodyModel, RecoversShapeFromPerturbedStart) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const MatrixX3d target = fam.shape(2);
  const Eigen::VectorXd init = perturbed(fam.params(2), 0.1, 11);
  const double before = max_vertex_error(pose_body_params(fam.model, init), target);
  BodyFitOptions o;
  o.lambda = 1e-6;
  const BodyFit fit = fit_body_model(fam.model, target, init, o);
  EXPECT_GT(before, 0.02);  // the start is centimetres off
  EXPECT_LT(max_vertex_error(fit.vertices, target), 1e-3) << "from " << before << " m";
  EXPECT_EQ(fit.lambda, 1e-6);
  EXPECT_NEAR(fit.fit_term, (fit.vertices - target).squaredNorm(), 1e-15);
  EXPECT_NEAR(fit.reg_term, (fit.params - init).squaredNorm(), 1e-12);
  EXPECT_LT(max_vertex_error(
                pose_body_params(fam.model, fit.params).rowwise() + fit.translation.transpose(),
                fit.vertices),
            1e-12);
  // Unregularized (lambda = 0) works as well: damping alone holds the directions that move no
  // vertex (the human's End Site joints).
  o.lambda = 0;
  EXPECT_LT(max_vertex_error(fit_body_model(fam.model, target, init, o).vertices, target), 1e-3);
}

TEST_P(FitBodyModel, RecoversShapeFromAnotherShapesParameters) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const MatrixX3d target = fam.shape(3);
  const Eigen::VectorXd init = fam.params(4);
  const double before = max_vertex_error(pose_body_params(fam.model, init), target);
  BodyFitOptions o;
  o.lambda = 1e-6;
  const BodyFit fit = fit_body_model(fam.model, target, init, o);
  EXPECT_GT(before, 0.02);
  EXPECT_LT(max_vertex_error(fit.vertices, target), 1e-3) << "from " << before << " m";
}

// The implicit fit (appendix "Implicit Surface Fitting") against f = the distance to a posed body
// surface (gradient: the unit vector from the closest point): from a perturbed start the fitted
// vertices end on the surface, and f's sum of squares drops by orders of magnitude.
TEST_P(FitBodyModel, ImplicitFitPutsTheVerticesOnTheSurface) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const TriMesh surface{fam.shape(2), fam.model.mesh.F};
  const ImplicitFunction distance = [&](const MatrixX3d& p, Eigen::VectorXd& values,
                                        MatrixX3d& gradients) {
    const std::vector<ClosestPoint> closest = closest_points_on_mesh(surface, p);
    values.resize(p.rows());
    gradients.setZero(p.rows(), 3);
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      const ClosestPoint& c = closest[static_cast<std::size_t>(i)];
      values(i) = c.distance;
      const Eigen::Vector3d q = c.barycentric[0] * surface.V.row(surface.F(c.face, 0)) +
                                c.barycentric[1] * surface.V.row(surface.F(c.face, 1)) +
                                c.barycentric[2] * surface.V.row(surface.F(c.face, 2));
      if (c.distance > 0) gradients.row(i) = (p.row(i).transpose() - q).transpose() / c.distance;
    }
  };
  const Eigen::VectorXd init = perturbed(fam.params(2), 0.05, 5);
  const MatrixX3d start = pose_body_params(fam.model, init);
  Eigen::VectorXd before;
  MatrixX3d unused;
  distance(start, before, unused);
  BodyFitOptions o;
  o.lambda = 1e-6;
  const BodyFit fit = fit_body_model_to_implicit(fam.model, distance, init, o);
  Eigen::VectorXd after;
  distance(fit.vertices, after, unused);
  EXPECT_GT(before.maxCoeff(), 0.01);  // the start is centimetres off the surface
  EXPECT_LT(after.maxCoeff(), 2e-3) << "from " << before.maxCoeff() << " m";
  EXPECT_LT(fit.fit_term, 1e-3 * before.squaredNorm());
  EXPECT_NEAR(fit.fit_term, after.squaredNorm(), 1e-12);
  // f returning the wrong number of values is refused by name.
  const ImplicitFunction wrong = [](const MatrixX3d&, Eigen::VectorXd& v, MatrixX3d& g) {
    v.resize(1);
    g.resize(1, 3);
  };
  EXPECT_THROW(fit_body_model_to_implicit(fam.model, wrong, init, o), InputError);
}

TEST_P(FitBodyModel, TranslationAbsorbsAGlobalShift) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const Eigen::Vector3d shift(0.05, -0.03, 0.08);
  const MatrixX3d target = fam.shape(0).rowwise() + shift.transpose();
  BodyFitOptions o;
  o.lambda = 1e-6;
  const BodyFit fit = fit_body_model(fam.model, target, fam.params(0), o);
  EXPECT_LT((fit.translation - shift).norm(), 1e-5);
  EXPECT_LT(max_vertex_error(fit.vertices, target), 1e-5);
  // Without the translation the body must lean and stretch to follow: a visible residual.
  o.fit_translation = false;
  o.max_iterations = 10;  // enough to see it cannot follow
  const BodyFit pinned = fit_body_model(fam.model, target, fam.params(0), o);
  EXPECT_EQ(pinned.translation, Eigen::Vector3d::Zero());
  EXPECT_GT(max_vertex_error(pinned.vertices, target), 0.01);
}

TEST_P(FitBodyModel, BalancedLambdaEqualizesTheTerms) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const MatrixX3d target = fam.shape(3);
  const Eigen::VectorXd init = fam.params(4);
  const auto start = std::chrono::steady_clock::now();
  const BodyFit fit = fit_body_model(fam.model, target, init);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "[ info     ] %s, %d vertices, %d parameters: balanced fit %.3f s, %d iterations, "
      "lambda %.4g, fit %.4g m^2, reg %.4g\n",
      GetParam() == FamilyKind::kHuman ? "human" : "animal", static_cast<int>(target.rows()),
      static_cast<int>(init.size()), seconds, fit.iterations, fit.lambda, fit.fit_term,
      fit.reg_term);
  EXPECT_GT(fit.lambda, 0);
  EXPECT_GT(fit.reg_term, 0);
  EXPECT_NEAR(fit.fit_term / (fit.lambda * fit.reg_term), 1.0, 0.05);
  const double initial = (pose_body_params(fam.model, init) - target).squaredNorm();
  EXPECT_LT(fit.fit_term, initial);
  EXPECT_LE(max_vertex_error(fit.vertices, target),
            max_vertex_error(pose_body_params(fam.model, init), target));
  // Every round refits from init, so the reported lambda given explicitly gives the same fit.
  BodyFitOptions o;
  o.lambda = fit.lambda;
  const BodyFit again = fit_body_model(fam.model, target, init, o);
  EXPECT_LT((again.params - fit.params).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(again.fit_term, fit.fit_term, 1e-12 * fit.fit_term);
  // No balancing rounds: the first fit's lambda = 1.
  o.lambda = -1;
  o.balance_rounds = 0;
  EXPECT_EQ(fit_body_model(fam.model, target, init, o).lambda, 1.0);
}

// What e_t measures: an exact body shape is explained to rounding, 2 cm bumps that no pose or
// shape makes are not.
TEST_P(FitBodyModel, NonBodyDeformationLeavesAResidual) {
  REQUIRE_CLIP_FOR(GetParam());
  const Family& fam = family(GetParam());
  const MatrixX3d exact = fam.shape(5);
  MatrixX3d bumpy = exact;
  const double k = 2 * M_PI / 0.15;  // 15 cm wavelength
  for (Eigen::Index i = 0; i < bumpy.rows(); ++i) {
    const Eigen::RowVector3d v = exact.row(i);
    bumpy.row(i) += 0.02 * Eigen::RowVector3d(std::sin(k * v.y()) * std::cos(k * v.z()),
                                              std::sin(k * v.z() + 1.0) * std::cos(k * v.x()),
                                              std::sin(k * v.x() + 2.0) * std::cos(k * v.y()));
  }
  const Eigen::VectorXd init = perturbed(fam.params(5), 0.05, 5);
  BodyFitOptions o;
  o.lambda = 1e-6;
  const BodyFit fit_exact = fit_body_model(fam.model, exact, init, o);
  const BodyFit fit_bumpy = fit_body_model(fam.model, bumpy, init, o);
  const double e_exact = chamfer_hausdorff_reference(fit_exact.vertices, exact).hausdorff;
  const double e_bumpy = chamfer_hausdorff_reference(fit_bumpy.vertices, bumpy).hausdorff;
  EXPECT_LT(e_exact, 1e-4);
  EXPECT_GT(e_bumpy, 5e-3);
  EXPECT_LT(e_bumpy, 0.04);  // no worse than twice the bumps' amplitude: the body part fits
  // Balanced lambda: no lambda balances this residual (q stays above 1); a fit still comes
  // back, fitting better than the start and leaving the bumps.
  BodyFitOptions b;
  b.balance_rounds = 3;
  const BodyFit balanced = fit_body_model(fam.model, bumpy, init, b);
  EXPECT_GT(balanced.lambda, 0);
  EXPECT_TRUE(balanced.vertices.allFinite());
  EXPECT_LT(balanced.fit_term, (pose_body_params(fam.model, init) - bumpy).squaredNorm());
  EXPECT_GT(chamfer_hausdorff_reference(balanced.vertices, bumpy).hausdorff, 5e-3);
}

INSTANTIATE_TEST_SUITE_P(Families, FitBodyModel,
                         ::testing::Values(FamilyKind::kAnimal, FamilyKind::kHuman));

TEST(FitBodyModelInputs, BadInputsNameTheProblem) {
  const Family& fam = family(FamilyKind::kAnimal);
  const MatrixX3d target = fam.shape(0);
  const Eigen::VectorXd init = fam.params(0);
  const auto message = [&](const MatrixX3d& t, const Eigen::VectorXd& p,
                           const BodyFitOptions& o) -> std::string {
    try {
      fit_body_model(fam.model, t, p, o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no InputError";
  };
  const BodyFitOptions defaults;
  EXPECT_NE(message(target.topRows(target.rows() - 1), init, defaults)
                .find("target has " + std::to_string(target.rows() - 1)),
            std::string::npos);
  EXPECT_NE(message(target, init.head(init.size() - 1), defaults).find("init has"),
            std::string::npos);
  MatrixX3d nan_target = target;
  nan_target(7, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(nan_target, init, defaults).find("target has NaN"), std::string::npos);
  Eigen::VectorXd inf_init = init;
  inf_init(3) = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(target, inf_init, defaults).find("init has NaN/Inf"), std::string::npos);
  BodyFitOptions bad = defaults;
  bad.max_iterations = 0;
  EXPECT_NE(message(target, init, bad).find("max_iterations"), std::string::npos);
  bad = defaults;
  bad.balance_rounds = -1;
  EXPECT_NE(message(target, init, bad).find("balance_rounds"), std::string::npos);
  bad = defaults;
  bad.lambda = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(target, init, bad).find("lambda"), std::string::npos);
  EXPECT_THROW(pose_body_params(fam.model, init.head(3)), InputError);
}

}  // namespace
}  // namespace arapd::geometry
