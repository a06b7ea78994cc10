// Tests of svd3x3 (scalar and batched, every SIMD level the CPU has) against Eigen::JacobiSVD in
// double on a corpus of awkward matrices: random, near-singular, rank 1 and 0, rotations,
// reflections, repeated singular values, and scales 1e-6 / 1e6.
#include "geometry/kernels/svd3x3.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "geometry/core/error.h"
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

// The batched path at best_simd_level() over awkward counts (1, 7, 8, 9, whole corpus): same
// properties, and close to the scalar path (they may differ by FMA contraction only).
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

// Batched outputs in structure-of-arrays layout, each array padded past count with a NaN sentinel
// that must survive (the tail group must not write past count).
struct Batch {
  static constexpr int kGuard = 16;
  std::int64_t count = 0;
  std::vector<std::vector<float>> u, s, v;

  Eigen::Matrix3f U(std::int64_t m) const { return matrix(u, m); }
  Eigen::Matrix3f V(std::int64_t m) const { return matrix(v, m); }
  Eigen::Vector3f sigma(std::int64_t m) const { return {s[0][m], s[1][m], s[2][m]}; }
  static Eigen::Matrix3f matrix(const std::vector<std::vector<float>>& x, std::int64_t m) {
    Eigen::Matrix3f X;
    for (int k = 0; k < 9; ++k) X(k / 3, k % 3) = x[k][m];
    return X;
  }
  bool guards_intact() const {
    for (const auto* set : {&u, &s, &v}) {
      for (const std::vector<float>& x : *set) {
        for (std::int64_t m = count; m < count + kGuard; ++m) {
          if (!std::isnan(x[m])) return false;
        }
      }
    }
    return true;
  }
};

Batch run_batched(const std::vector<Case>& cases, std::int64_t count, SimdLevel level) {
  const std::size_t padded = static_cast<std::size_t>(count) + Batch::kGuard;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::vector<float>> a(9, std::vector<float>(padded, 0.f));
  Batch out;
  out.count = count;
  out.u.assign(9, std::vector<float>(padded, nan));
  out.v.assign(9, std::vector<float>(padded, nan));
  out.s.assign(3, std::vector<float>(padded, nan));
  for (std::int64_t m = 0; m < count; ++m) {
    for (int k = 0; k < 9; ++k) a[k][m] = static_cast<float>(cases[m].A(k / 3, k % 3));
  }
  const float* ap[9];
  float *up[9], *vp[9], *sp[3];
  for (int k = 0; k < 9; ++k) {
    ap[k] = a[k].data();
    up[k] = out.u[k].data();
    vp[k] = out.v[k].data();
  }
  for (int k = 0; k < 3; ++k) sp[k] = out.s[k].data();
  svd3x3(count, ap, up, sp, vp, level);
  return out;
}

// The corpus in a fixed shuffled order (so that small counts mix kinds) followed by fresh random
// Gaussian matrices: 2408 matrices in all.
std::vector<Case> shuffled_corpus() {
  std::vector<Case> cases = corpus();
  std::mt19937_64 rng(11);
  std::shuffle(cases.begin(), cases.end(), rng);
  std::normal_distribution<double> g;
  for (int k = 0; k < 1000; ++k) {
    Eigen::Matrix3d A;
    for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = g(rng);
    cases.push_back({"fresh_random", A});
  }
  return cases;
}

class Svd3x3Simd : public ::testing::TestWithParam<SimdLevel> {};

// Each SIMD path on awkward counts (not multiples of 8 or 16): against the double reference, and
// against the default path on the same inputs (same algorithm; FMA contraction may move the last
// bits). Factors are compared only where the singular values are separated, where they are unique.
TEST_P(Svd3x3Simd, MatchesReferenceAndDefaultPath) {
  const SimdLevel level = GetParam();
  if (level > hardware_simd_level()) {
    GTEST_SKIP() << "this CPU lacks SIMD level " << simd_level_name(level) << " (best is "
                 << simd_level_name(hardware_simd_level()) << ")";
  }
  const std::vector<Case> cases = shuffled_corpus();
  for (std::int64_t count : {std::int64_t{1}, std::int64_t{7}, std::int64_t{15}, std::int64_t{17},
                             std::int64_t{1001}, static_cast<std::int64_t>(cases.size())}) {
    SCOPED_TRACE("level " + std::string(simd_level_name(level)) + ", count " + std::to_string(count));
    const Batch got = run_batched(cases, count, level);
    const Batch base = run_batched(cases, count, SimdLevel::kDefault);
    EXPECT_TRUE(got.guards_intact()) << "wrote past count";
    double worst_recon = 0, worst_sigma = 0, worst_vs_default = 0;
    for (std::int64_t m = 0; m < count; ++m) {
      check(cases[m], got.U(m), got.sigma(m), got.V(m), &worst_recon, &worst_sigma);
      const float scale = std::max(static_cast<float>(cases[m].A.cwiseAbs().maxCoeff()), 1e-30f);
      const Eigen::Vector3f s = got.sigma(m);
      const float ds = (s - base.sigma(m)).cwiseAbs().maxCoeff() / scale;
      EXPECT_LE(ds, 2e-6f) << cases[m].name;
      worst_vs_default = std::max(worst_vs_default, static_cast<double>(ds));
      if (s(0) - s(1) > 1e-2f * scale && s(1) - std::abs(s(2)) > 1e-2f * scale) {
        EXPECT_LE((got.U(m) - base.U(m)).cwiseAbs().maxCoeff(), 1e-4f) << cases[m].name;
        EXPECT_LE((got.V(m) - base.V(m)).cwiseAbs().maxCoeff(), 1e-4f) << cases[m].name;
      }
    }
    if (count == static_cast<std::int64_t>(cases.size())) {
      std::printf("%s: worst relative reconstruction %.3g, singular values %.3g, vs default %.3g\n",
                  simd_level_name(level), worst_recon, worst_sigma, worst_vs_default);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllLevels, Svd3x3Simd,
                         ::testing::Values(SimdLevel::kDefault, SimdLevel::kAvx2,
                                           SimdLevel::kAvx512),
                         [](const ::testing::TestParamInfo<SimdLevel>& info) {
                           return std::string(simd_level_name(info.param));
                         });

TEST(Svd3x3, BestLevelIsSupportedAndHigherLevelsThrow) {
  EXPECT_LE(best_simd_level(), hardware_simd_level());  // ARAPD_ISA only lowers it
  const SimdLevel best = hardware_simd_level();
  std::vector<float> a(9, 1.f), s(3);
  const float* ap[9];
  float* sp[3];
  for (int k = 0; k < 9; ++k) ap[k] = a.data() + k;
  for (int k = 0; k < 3; ++k) sp[k] = s.data() + k;
  EXPECT_NO_THROW(svd3x3(1, ap, nullptr, sp, nullptr, best));
  if (best == SimdLevel::kAvx512) GTEST_SKIP() << "this CPU runs every level";
  EXPECT_THROW(svd3x3(1, ap, nullptr, sp, nullptr, SimdLevel::kAvx512), InputError);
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
