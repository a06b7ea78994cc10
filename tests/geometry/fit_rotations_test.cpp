// Tests of fit_rotations (float32 batched path) against known maps and against
// fit_rotations_reference (double, Eigen::JacobiSVD).
#include "geometry/fit_rotations.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "geometry/adjacency.h"
#include "geometry/error.h"
#include "geometry/icosphere.h"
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
}

}  // namespace
}  // namespace arapd::geometry
