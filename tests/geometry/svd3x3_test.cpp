// Tests of svd3x3 (scalar and batched) against Eigen::JacobiSVD in double on a corpus of awkward
// matrices: random, near-singular, rank 1 and 0, rotations, reflections, repeated singular
// values, and scales 1e-6 / 1e6.
#include "geometry/svd3x3.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

using testing::random_rotation;

struct Case {
  std::string name;
  Eigen::Matrix3d A;
};

Eigen::Matrix3d usv(std::mt19937_64& rng, double s0, double s1, double s2) {
  return random_rotation(rng) * Eigen::Vector3d(s0, s1, s2).asDiagonal() *
         random_rotation(rng).transpose();
}

std::vector<Case> corpus() {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> uni(0.2, 2.0);
  std::vector<Case> cases;
  auto add = [&](const std::string& name, const Eigen::Matrix3d& A) {
    cases.push_back({name, A});
  };
  for (int k = 0; k < 400; ++k) {
    Eigen::Matrix3d A;
    for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = g(rng);
    add("random", A);
  }
  for (int k = 0; k < 200; ++k) {
    // noisy rotations times anisotropic scales: the covariances of ARAP fits
    Eigen::Matrix3d A =
        random_rotation(rng) * Eigen::Vector3d(uni(rng), uni(rng), uni(rng)).asDiagonal();
    for (int i = 0; i < 9; ++i) A(i / 3, i % 3) += 0.05 * g(rng);
    add("noisy_rotation", A);
  }
  for (int k = 0; k < 50; ++k) {
    add("near_singular", usv(rng, 1.0, 1e-3, 1e-7));
    add("near_singular_neg", usv(rng, 1.0, 0.5, -1e-6));
    add("rank2", usv(rng, 2.0, 0.7, 0.0));
    Eigen::Vector3d a(g(rng), g(rng), g(rng)), b(g(rng), g(rng), g(rng));
    add("rank1", a * b.transpose());
    add("rotation", random_rotation(rng));
    add("reflection", random_rotation(rng) * Eigen::Vector3d(1, 1, -1).asDiagonal());
    add("reflection_scaled", usv(rng, 3.0, 2.0, -1.0));
    add("duplicate_12", usv(rng, 2.0, 2.0, 1.0));
    add("duplicate_23", usv(rng, 3.0, 1.0, 1.0));
    add("duplicate_23_neg", usv(rng, 3.0, 1.0, -1.0));
    add("triple", usv(rng, 1.5, 1.5, 1.5));
    add("scale_1e-6", 1e-6 * usv(rng, 1.0, 0.3, 0.1));
    add("scale_1e6", 1e6 * usv(rng, 1.0, 0.3, -0.1));
    Eigen::Matrix3d A;
    for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = g(rng);
    add("random_1e-6", 1e-6 * A);
    add("random_1e6", 1e6 * A);
  }
  add("zero", Eigen::Matrix3d::Zero());
  add("identity", Eigen::Matrix3d::Identity());
  add("minus_identity", -Eigen::Matrix3d::Identity());
  add("diag", Eigen::Vector3d(1, 2, 3).asDiagonal());
  add("diag_neg", Eigen::Vector3d(-1, 2, 3).asDiagonal());
  Eigen::Matrix3d perm;
  perm << 0, 1, 0, 0, 0, 1, 1, 0, 0;
  add("permutation", perm);
  perm << 0, 1, 0, 1, 0, 0, 0, 0, 1;
  add("odd_permutation", perm);
  Eigen::Matrix3d single = Eigen::Matrix3d::Zero();
  single(1, 2) = 4.0;
  add("single_entry", single);
  return cases;
}

// Checks one result against the double reference; tolerances are relative to max |a_ij|.
void check(const Case& c, const Eigen::Matrix3f& U, const Eigen::Vector3f& s,
           const Eigen::Matrix3f& V, double* worst_recon, double* worst_sigma) {
  const Eigen::Matrix3d Ud = U.cast<double>(), Vd = V.cast<double>();
  const Eigen::Vector3d sd = s.cast<double>();
  const double scale = std::max(c.A.cwiseAbs().maxCoeff(), 1e-300);
  SCOPED_TRACE(c.name);
  ASSERT_TRUE(U.allFinite() && s.allFinite() && V.allFinite());
  const double recon = (Ud * sd.asDiagonal() * Vd.transpose() - c.A).cwiseAbs().maxCoeff() / scale;
  EXPECT_LE(recon, 4e-6) << "A =\n" << c.A;
  EXPECT_LE((Ud.transpose() * Ud - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1.5e-6);
  EXPECT_LE((Vd.transpose() * Vd - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1.5e-6);
  EXPECT_NEAR(Ud.determinant(), 1.0, 1e-6);
  EXPECT_NEAR(Vd.determinant(), 1.0, 1e-6);
  // sorted: sigma0 >= sigma1 >= |sigma2|
  EXPECT_GE(sd(0) - sd(1), -1e-6 * scale);
  EXPECT_GE(sd(1) - std::abs(sd(2)), -1e-6 * scale);
  const Eigen::Vector3d ref = Eigen::JacobiSVD<Eigen::Matrix3d>(c.A).singularValues();
  const double serr =
      (Eigen::Vector3d(sd(0), sd(1), std::abs(sd(2))) - ref).cwiseAbs().maxCoeff() / scale;
  EXPECT_LE(serr, 2e-6) << "ref " << ref.transpose() << " got " << sd.transpose();
  const double det = c.A.determinant();
  if (std::abs(det) > 1e-3 * scale * scale * scale) {
    EXPECT_EQ(sd(2) < 0, det < 0) << "sign of sigma2 must follow det A";
  }
  *worst_recon = std::max(*worst_recon, recon);
  *worst_sigma = std::max(*worst_sigma, serr);
}

TEST(Svd3x3, ScalarMatchesReferenceOnCorpus) {
  double worst_recon = 0, worst_sigma = 0;
  for (const Case& c : corpus()) {
    const Svd3x3 r = svd3x3(Eigen::Matrix3f(c.A.cast<float>()));
    check(c, r.U, r.sigma, r.V, &worst_recon, &worst_sigma);
  }
  std::printf("scalar: worst relative reconstruction %.3g, singular values %.3g\n", worst_recon,
              worst_sigma);
}

TEST(Svd3x3, ZeroGivesIdentityFactors) {
  const Svd3x3 r = svd3x3(Eigen::Matrix3f::Zero());
  EXPECT_TRUE(r.U.isIdentity(1e-6f));
  EXPECT_TRUE(r.V.isIdentity(1e-6f));
  EXPECT_TRUE(r.sigma.isZero(0));
}

// The batched path over awkward counts (1, 7, 8, 9, whole corpus): same properties, and close to
// the scalar path (they may differ by FMA contraction only).
TEST(Svd3x3, BatchedMatchesScalar) {
  const std::vector<Case> cases = corpus();
  for (std::int64_t count : {std::int64_t{1}, std::int64_t{7}, std::int64_t{8}, std::int64_t{9},
                             static_cast<std::int64_t>(cases.size())}) {
    std::vector<std::vector<float>> a(9, std::vector<float>(count)),
        u(9, std::vector<float>(count)), v(9, std::vector<float>(count)),
        s(3, std::vector<float>(count));
    for (std::int64_t m = 0; m < count; ++m) {
      for (int k = 0; k < 9; ++k) a[k][m] = static_cast<float>(cases[m].A(k / 3, k % 3));
    }
    const float* ap[9];
    float *up[9], *vp[9], *sp[3];
    for (int k = 0; k < 9; ++k) {
      ap[k] = a[k].data();
      up[k] = u[k].data();
      vp[k] = v[k].data();
    }
    for (int k = 0; k < 3; ++k) sp[k] = s[k].data();
    svd3x3(count, ap, up, sp, vp);
    double worst_recon = 0, worst_sigma = 0;
    for (std::int64_t m = 0; m < count; ++m) {
      Eigen::Matrix3f U, V;
      Eigen::Vector3f sig;
      for (int k = 0; k < 9; ++k) {
        U(k / 3, k % 3) = u[k][m];
        V(k / 3, k % 3) = v[k][m];
      }
      for (int k = 0; k < 3; ++k) sig(k) = s[k][m];
      check(cases[m], U, sig, V, &worst_recon, &worst_sigma);
      const Svd3x3 r = svd3x3(Eigen::Matrix3f(cases[m].A.cast<float>()));
      const float scale = std::max(static_cast<float>(cases[m].A.cwiseAbs().maxCoeff()), 1e-30f);
      EXPECT_LE((r.sigma - sig).cwiseAbs().maxCoeff(), 2e-6f * scale) << cases[m].name;
    }
    if (count == static_cast<std::int64_t>(cases.size())) {
      std::printf("batched: worst relative reconstruction %.3g, singular values %.3g\n",
                  worst_recon, worst_sigma);
    }
  }
}

TEST(Svd3x3, BatchedSkipsNullOutputs) {
  std::vector<float> a(9 * 5, 0.5f), s(3 * 5);
  const float* ap[9];
  float* sp[3];
  for (int k = 0; k < 9; ++k) ap[k] = a.data() + 5 * k;
  for (int k = 0; k < 3; ++k) sp[k] = s.data() + 5 * k;
  svd3x3(5, ap, nullptr, sp, nullptr);
  // all-0.5 matrix: rank 1, sigma0 = 1.5
  for (int m = 0; m < 5; ++m) EXPECT_NEAR(s[m], 1.5f, 1e-6f);
  svd3x3(0, ap, nullptr, nullptr, nullptr);  // empty batch is a no-op
}

}  // namespace
}  // namespace arapd::geometry
