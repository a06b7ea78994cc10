// Tests of fit_rotations (float32 batched path, every SIMD level the CPU has) against known maps
// and against fit_rotations_reference (double, Eigen::JacobiSVD).
#include "geometry/kernels/fit_rotations.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "geometry/core/error.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

using testing::random_rotation;
using testing::rigid_transform;
using testing::smooth_deform;

// Ring scale l_i = (sum_j |dp|^2 + |dq|^2)^(1/2), the unit of the documented tolerances.
Eigen::VectorXd ring_scale(const MatrixX3d& P, const MatrixX3d& Q, const Adjacency& adj) {
  Eigen::VectorXd l(adj.num_vertices());
  for (Index i = 0; i < adj.num_vertices(); ++i) {
    double s = 0;
    for (const Index* it = adj.begin(i); it != adj.end(i); ++it) {
      s += (P.row(i) - P.row(*it)).squaredNorm() + (Q.row(i) - Q.row(*it)).squaredNorm();
    }
    l(i) = std::sqrt(s);
  }
  return l;
}

// The shapes as they reach the float path: the references see the same float-rounded inputs.
MatrixX3d rounded(const MatrixX3d& X) {
  return X.cast<float>().cast<double>();
}

TEST(FitRotations, RigidMotionOfIcosphereIsExact) {
  std::mt19937_64 rng(1);
  const TriMesh mesh = icosphere(8);
  const Adjacency adj = adjacency(mesh.F, static_cast<Index>(mesh.V.rows()));
  for (double scale : {1.0, 1e-6, 1e6}) {
    const Eigen::Matrix3d R = random_rotation(rng);
    const MatrixX3d P = rounded(scale * mesh.V);
    const MatrixX3d Q = rounded(rigid_transform(P, R, Eigen::RowVector3d(0.3, -0.2, 0.1) * scale));
    std::vector<Eigen::Matrix3d> maps;
    Eigen::VectorXd r;
    fit_rotations(P, Q, adj, {}, &maps, &r);
    const Eigen::VectorXd l = ring_scale(P, Q, adj);
    for (Index i = 0; i < adj.num_vertices(); ++i) {
      EXPECT_LE(r(i), 1e-5 * l(i)) << "scale " << scale << " vertex " << i;
      EXPECT_LE((maps[i] - R).cwiseAbs().maxCoeff(), 1e-5) << "scale " << scale;
    }
  }
}

// Disjoint stars (a centre joined to 5 random points), each moved by its own rotation: the
// centre's fit must return exactly that rotation with zero residual; the leaves (one neighbour)
// also fit exactly.
TEST(FitRotations, RecoversKnownRotationPerVertex) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g;
  const int stars = 37, leaves = 5;
  const Index n = stars * (leaves + 1);
  MatrixX3d P(n, 3), Q(n, 3);
  Adjacency adj;
  adj.offsets.assign(1, 0);
  std::vector<Eigen::Matrix3d> truth;
  for (int s = 0; s < stars; ++s) {
    const Index c = s * (leaves + 1);
    const Eigen::Matrix3d R = random_rotation(rng);
    truth.push_back(R);
    const Eigen::RowVector3d t(g(rng), g(rng), g(rng));
    for (int k = 0; k <= leaves; ++k) {
      P.row(c + k) = Eigen::RowVector3d(g(rng), g(rng), g(rng));
      Q.row(c + k) = P.row(c + k) * R.transpose() + t;
    }
    for (int k = 1; k <= leaves; ++k) adj.neighbors.push_back(c + k);
    adj.offsets.push_back(static_cast<Index>(adj.neighbors.size()));
    for (int k = 1; k <= leaves; ++k) {
      adj.neighbors.push_back(c);
      adj.offsets.push_back(static_cast<Index>(adj.neighbors.size()));
    }
  }
  std::vector<Eigen::Matrix3d> maps;
  Eigen::VectorXd r;
  fit_rotations(rounded(P), rounded(Q), adj, {}, &maps, &r);
  for (int s = 0; s < stars; ++s) {
    const Index c = s * (leaves + 1);
    EXPECT_LE((maps[c] - truth[s]).cwiseAbs().maxCoeff(), 1e-5);
    for (int k = 0; k <= leaves; ++k) {
      EXPECT_LE(r(c + k), 1e-5) << "star " << s << " vertex " << k;
      EXPECT_NEAR(maps[c + k].determinant(), 1.0, 1e-5);
    }
  }
}

TEST(FitRotations, SimilarityRecoversScale) {
  std::mt19937_64 rng(3);
  const TriMesh mesh = icosphere(6);
  const Adjacency adj = adjacency(mesh.F, static_cast<Index>(mesh.V.rows()));
  const Eigen::Matrix3d R = random_rotation(rng);
  const double s = 1.7;
  const MatrixX3d P = rounded(mesh.V);
  const MatrixX3d Q = rounded(rigid_transform(P, s * R, Eigen::RowVector3d(1, 2, 3)));
  FitRotationsOptions sim;
  sim.mode = FitMode::kSimilarity;
  std::vector<Eigen::Matrix3d> maps;
  Eigen::VectorXd r, r_rigid, r_ref;
  fit_rotations(P, Q, adj, sim, &maps, &r);
  fit_rotations(P, Q, adj, {}, nullptr, &r_rigid);
  fit_rotations_reference(P, Q, adj, {}, nullptr, &r_ref);
  const Eigen::VectorXd l = ring_scale(P, Q, adj);
  for (Index i = 0; i < adj.num_vertices(); ++i) {
    EXPECT_LE((maps[i] - s * R).cwiseAbs().maxCoeff(), 2e-5);
    EXPECT_LE(r(i), 1e-5 * l(i));
    // rigid cannot absorb the scale: r_i = (s - 1) |P ring|, as the reference says
    EXPECT_NEAR(r_rigid(i), r_ref(i), 1e-5 * l(i));
    EXPECT_GT(r_rigid(i), 0.1 * l(i));
  }
}

TEST(FitRotations, AffineRecoversKnownMap) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g;
  const TriMesh mesh = icosphere(5);
  const Adjacency adj = adjacency(mesh.F, static_cast<Index>(mesh.V.rows()));
  Eigen::Matrix3d A;
  for (int k = 0; k < 9; ++k) A(k / 3, k % 3) = g(rng);
  A += 2 * Eigen::Matrix3d::Identity();
  const MatrixX3d P = rounded(mesh.V);
  const MatrixX3d Q = rounded(rigid_transform(P, A, Eigen::RowVector3d(0.5, 0, -1)));
  FitRotationsOptions aff;
  aff.mode = FitMode::kAffine;
  std::vector<Eigen::Matrix3d> maps;
  Eigen::VectorXd r;
  fit_rotations(P, Q, adj, aff, &maps, &r);
  const Eigen::VectorXd l = ring_scale(P, Q, adj);
  double worst = 0;
  for (Index i = 0; i < adj.num_vertices(); ++i) {
    worst = std::max(worst, (maps[i] - A).cwiseAbs().maxCoeff() / A.cwiseAbs().maxCoeff());
    EXPECT_LE(r(i), 1e-5 * l(i));
  }
  // Rings of a 252-vertex sphere are nearly flat (sigma_min(C) / sigma_max(C) ~ 1e-2), which
  // amplifies float32 rounding in the out-of-plane column of A.
  EXPECT_LE(worst, 1e-3);
}

// Pairs over a shared target set on awkward sizes, all three modes, against the double reference.
TEST(FitRotations, RandomDeformationsMatchReference) {
  std::mt19937_64 rng(5);
  for (int freq : {1, 3, 10}) {  // 12, 92, 1002 vertices
    const TriMesh mesh = icosphere(freq);
    const Index n = static_cast<Index>(mesh.V.rows());
    const Adjacency adj = adjacency(mesh.F, n);
    for (int B : {1, 7}) {
      const int T = 3;
      std::vector<MatrixX3d> Ps, Qs;
      std::vector<float> pdata, qdata;
      for (int b = 0; b < B; ++b) {
        Ps.push_back(rounded(smooth_deform(mesh.V, rng, 0.3)));
        for (Index i = 0; i < n; ++i) {
          for (int c = 0; c < 3; ++c) pdata.push_back(static_cast<float>(Ps.back()(i, c)));
        }
      }
      for (int t = 0; t < T; ++t) {
        Qs.push_back(rounded(smooth_deform(mesh.V, rng, 0.3)));
        for (Index i = 0; i < n; ++i) {
          for (int c = 0; c < 3; ++c) qdata.push_back(static_cast<float>(Qs.back()(i, c)));
        }
      }
      std::vector<Index> pairs;
      for (int b = 0; b < B; ++b) pairs.push_back((b * 2 + 1) % T);
      for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
        FitRotationsOptions opt;
        opt.mode = mode;
        std::vector<float> maps(static_cast<std::size_t>(9) * B * n),
            r(static_cast<std::size_t>(B) * n);
        fit_rotations(ShapeStackView{pdata.data(), B, n}, ShapeStackView{qdata.data(), T, n}, pairs,
                      adj, opt, maps.data(), r.data());
        double worst = 0;
        for (int b = 0; b < B; ++b) {
          std::vector<Eigen::Matrix3d> ref_maps;
          Eigen::VectorXd ref_r;
          fit_rotations_reference(Ps[b], Qs[pairs[b]], adj, opt, &ref_maps, &ref_r);
          const Eigen::VectorXd l = ring_scale(Ps[b], Qs[pairs[b]], adj);
          for (Index i = 0; i < n; ++i) {
            const double err = std::abs(r[b * n + i] - ref_r(i)) / l(i);
            worst = std::max(worst, err);
            EXPECT_LE(err, 1e-5) << "mode " << static_cast<int>(mode) << " freq " << freq;
            if (mode == FitMode::kRigid) {
              Eigen::Matrix3d R;
              for (int k = 0; k < 9; ++k) R(k / 3, k % 3) = maps[(b * n + i) * 9 + k];
              EXPECT_LE((R - ref_maps[i]).cwiseAbs().maxCoeff(), 1e-4);
              EXPECT_NEAR(R.determinant(), 1.0, 1e-5);
            }
          }
        }
        if (freq == 10 && B == 7) {
          std::printf("mode %d: worst |r - r_ref| / l_i = %.3g\n", static_cast<int>(mode), worst);
        }
      }
    }
  }
}

TEST(FitRotations, MirroredTargetStillGivesProperRotations) {
  const TriMesh mesh = icosphere(4);
  const Adjacency adj = adjacency(mesh.F, static_cast<Index>(mesh.V.rows()));
  const MatrixX3d P = rounded(mesh.V);
  const MatrixX3d Q = P * Eigen::Vector3d(1, 1, -1).asDiagonal();
  std::vector<Eigen::Matrix3d> maps;
  Eigen::VectorXd r, r_ref;
  fit_rotations(P, Q, adj, {}, &maps, &r);
  fit_rotations_reference(P, Q, adj, {}, nullptr, &r_ref);
  const Eigen::VectorXd l = ring_scale(P, Q, adj);
  for (Index i = 0; i < adj.num_vertices(); ++i) {
    EXPECT_NEAR(maps[i].determinant(), 1.0, 1e-5);
    EXPECT_LE((maps[i].transpose() * maps[i] - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
              2e-6);
    EXPECT_NEAR(r(i), r_ref(i), 1e-5 * l(i));
  }
}

// Isolated vertex, single neighbour, collinear neighbours: valid rotation and exact residual.
TEST(FitRotations, DegenerateRings) {
  MatrixX3d P(6, 3), Q(6, 3);
  P << 0, 0, 0,                      // 0: isolated
      0, 0, 0,                       // 1: single neighbour 2
      1, 0, 0,                       // 2
      0, 0, 0,                       // 3: collinear neighbours 4, 5
      1, 0, 0,                       // 4
      -2, 0, 0;                      // 5
  Q << 5, 5, 5,                      // isolated
      0, 0, 0, 0, 2, 0,              // edge length 1 -> 2, rotated
      0, 0, 0, 0, 0, 1.5, 0, 0, -2;  // collinear, rotated, one edge stretched
  Adjacency adj;
  adj.offsets = {0, 0, 1, 2, 4, 5, 6};
  adj.neighbors = {2, 1, 4, 5, 3, 3};
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    FitRotationsOptions opt;
    opt.mode = mode;
    std::vector<Eigen::Matrix3d> maps;
    Eigen::VectorXd r, r_ref;
    fit_rotations(P, Q, adj, opt, &maps, &r);
    fit_rotations_reference(P, Q, adj, opt, nullptr, &r_ref);
    for (int i = 0; i < 6; ++i) {
      ASSERT_TRUE(maps[i].allFinite());
      if (mode == FitMode::kRigid) {
        EXPECT_NEAR(maps[i].determinant(), 1.0, 1e-5);
      }
      EXPECT_NEAR(r(i), r_ref(i), 1e-5) << "mode " << static_cast<int>(mode) << " vertex " << i;
    }
    EXPECT_NEAR(r(0), 0.0, 1e-12);
    if (mode == FitMode::kRigid) {
      EXPECT_TRUE(maps[0].isIdentity(1e-6));
      EXPECT_NEAR(r(1), 1.0, 1e-6);  // | |dq| - |dp| | = |2 - 1|
      EXPECT_NEAR(r(3), 0.5, 1e-6);  // edges 1 -> 1.5 and 2 -> 2 along one line
    } else {
      EXPECT_NEAR(r(1), 0.0, 1e-6);  // a scale absorbs one edge
    }
  }
}

TEST(FitRotations, BareFitsMatchReference) {
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.2, 2.0);
  for (int count : {1, 7, 1000}) {
    std::vector<Eigen::Matrix3d> M(count);
    std::vector<float> Mf(9 * count), R(9 * count);
    for (int m = 0; m < count; ++m) {
      M[m] = random_rotation(rng) * Eigen::Vector3d(u(rng), u(rng), u(rng)).asDiagonal();
      for (int k = 0; k < 9; ++k) M[m](k / 3, k % 3) += 0.05 * g(rng);
      M[m] = M[m].cast<float>().cast<double>().eval();
      for (int k = 0; k < 9; ++k) Mf[9 * m + k] = static_cast<float>(M[m](k / 3, k % 3));
    }
    fit_rotations(count, Mf.data(), R.data());
    const std::vector<Eigen::Matrix3d> ref = fit_rotations_reference(M);
    for (int m = 0; m < count; ++m) {
      Eigen::Matrix3d Rm;
      for (int k = 0; k < 9; ++k) Rm(k / 3, k % 3) = R[9 * m + k];
      EXPECT_LE((Rm - ref[m]).cwiseAbs().maxCoeff(), 1e-4);
      EXPECT_NEAR(Rm.determinant(), 1.0, 1e-5);
    }
  }
}

// A random symmetric graph on n vertices with rings of 0 to ~24 neighbours (isolated vertices,
// single edges, and rings longer than a lane group's usual 6), sorted as adjacency() sorts them.
Adjacency random_graph(Index n, std::mt19937_64& rng) {
  std::vector<std::vector<Index>> ring(n);
  std::uniform_int_distribution<Index> pick(0, n - 1);
  std::uniform_int_distribution<int> degree(0, 12);
  for (Index i = 0; i < n; ++i) {
    for (int e = degree(rng); e > 0 && n > 1; --e) {
      const Index j = pick(rng);
      if (j == i) continue;
      ring[i].push_back(j);
      ring[j].push_back(i);
    }
  }
  Adjacency adj;
  adj.offsets.assign(1, 0);
  for (std::vector<Index>& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    adj.neighbors.insert(adj.neighbors.end(), r.begin(), r.end());
    adj.offsets.push_back(static_cast<Index>(adj.neighbors.size()));
  }
  return adj;
}

class FitRotationsSimd : public ::testing::TestWithParam<SimdLevel> {};

// Each SIMD path on vertex counts that are not multiples of the lane group (1, 7, 12, 17, 92,
// 1002, 1003) and on irregular rings, all three modes: residuals against the double reference
// within the documented 1e-5 l_i (so two paths may differ by 2e-5 l_i); rigid maps on the
// icospheres (whose singular values are separated) within 1e-4 of the reference. Affine fits only
// on the icospheres, whose rings are well conditioned.
TEST_P(FitRotationsSimd, MatchesReferenceAndDefaultPath) {
  const SimdLevel level = GetParam();
  if (level > hardware_simd_level()) {
    GTEST_SKIP() << "this CPU lacks SIMD level " << simd_level_name(level) << " (best is "
                 << simd_level_name(hardware_simd_level()) << ")";
  }
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g;
  struct Shape {
    Adjacency adj;
    MatrixX3d P, Q;
    bool separated;  // rigid maps are unique: compare them
  };
  std::vector<Shape> shapes;
  for (int freq : {1, 3, 10}) {
    const TriMesh mesh = icosphere(freq);
    const Index n = static_cast<Index>(mesh.V.rows());
    shapes.push_back({adjacency(mesh.F, n), rounded(smooth_deform(mesh.V, rng, 0.3)),
                      rounded(smooth_deform(mesh.V, rng, 0.3)), true});
  }
  for (Index n : {1, 7, 17, 1003}) {
    MatrixX3d P(n, 3), Q(n, 3);
    for (Index i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) {
        P(i, c) = g(rng);
        Q(i, c) = P(i, c) + 0.3 * g(rng);
      }
    }
    shapes.push_back({random_graph(n, rng), rounded(P), rounded(Q), false});
  }
  double worst_ref = 0, worst_default = 0;
  for (const Shape& sh : shapes) {
    const Index n = sh.adj.num_vertices();
    const Eigen::VectorXd l = ring_scale(sh.P, sh.Q, sh.adj);
    for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
      // The affine bound needs well-conditioned C (see the header); random rings lack that.
      if (mode == FitMode::kAffine && !sh.separated) continue;
      SCOPED_TRACE("level " + std::string(simd_level_name(level)) + ", n " + std::to_string(n) +
                   ", mode " + std::to_string(static_cast<int>(mode)));
      FitRotationsOptions opt, base;
      opt.mode = base.mode = mode;
      opt.simd = level;
      base.simd = SimdLevel::kDefault;
      std::vector<Eigen::Matrix3d> maps, base_maps, ref_maps;
      Eigen::VectorXd r, base_r, ref_r;
      fit_rotations(sh.P, sh.Q, sh.adj, opt, &maps, &r);
      fit_rotations(sh.P, sh.Q, sh.adj, base, &base_maps, &base_r);
      fit_rotations_reference(sh.P, sh.Q, sh.adj, opt, &ref_maps, &ref_r);
      for (Index i = 0; i < n; ++i) {
        const double scale = std::max(l(i), 1e-30);
        const double e_ref = std::abs(r(i) - ref_r(i)) / scale;
        const double e_default = std::abs(r(i) - base_r(i)) / scale;
        EXPECT_LE(e_ref, 1e-5) << "vertex " << i << " degree " << sh.adj.degree(i);
        EXPECT_LE(e_default, 2e-5) << "vertex " << i << " degree " << sh.adj.degree(i);
        worst_ref = std::max(worst_ref, e_ref);
        worst_default = std::max(worst_default, e_default);
        if (mode != FitMode::kRigid) continue;
        EXPECT_NEAR(maps[i].determinant(), 1.0, 1e-5);
        if (sh.separated) {
          EXPECT_LE((maps[i] - ref_maps[i]).cwiseAbs().maxCoeff(), 1e-4);
          EXPECT_LE((maps[i] - base_maps[i]).cwiseAbs().maxCoeff(), 1e-4);
        }
      }
    }
  }
  std::printf("%s: worst |r - r_ref| / l_i = %.3g, |r - r_default| / l_i = %.3g\n",
              simd_level_name(level), worst_ref, worst_default);
}

INSTANTIATE_TEST_SUITE_P(AllLevels, FitRotationsSimd,
                         ::testing::Values(SimdLevel::kDefault, SimdLevel::kAvx2,
                                           SimdLevel::kAvx512),
                         [](const ::testing::TestParamInfo<SimdLevel>& info) {
                           return std::string(simd_level_name(info.param));
                         });

TEST(FitRotations, RejectsBadInput) {
  const TriMesh mesh = icosphere(2);
  const Index n = static_cast<Index>(mesh.V.rows());
  const Adjacency adj = adjacency(mesh.F, n);
  std::vector<float> x(3 * n * 2, 0.f), r(n * 2);
  const ShapeStackView S{x.data(), 2, n};
  EXPECT_THROW(fit_rotations(S, S, {0}, adj, {}, nullptr, r.data()), InputError);
  EXPECT_THROW(fit_rotations(S, S, {0, 2}, adj, {}, nullptr, r.data()), InputError);
  EXPECT_THROW(fit_rotations(S, S, {0, -1}, adj, {}, nullptr, r.data()), InputError);
  const ShapeStackView wrong{x.data(), 1, n - 1};
  EXPECT_THROW(fit_rotations(wrong, S, {0}, adj, {}, nullptr, r.data()), InputError);
  EXPECT_NO_THROW(fit_rotations(S, S, {1, 0}, adj, {}, nullptr, r.data()));
  if (hardware_simd_level() != SimdLevel::kAvx512) {
    FitRotationsOptions too_high;
    too_high.simd = SimdLevel::kAvx512;
    EXPECT_THROW(fit_rotations(S, S, {1, 0}, adj, too_high, nullptr, r.data()), InputError);
  }
}

}  // namespace
}  // namespace arapd::geometry
