// Tests of r_deform: zero for rigid copies, agreement with the double reference fit plus a sorted
// nearest-rank percentile, the top-K mean, monotonicity in the deformation amplitude.
#include "geometry/kernels/r_deform.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/test_shapes.h"

namespace arapd::geometry {
namespace {

using testing::random_rotation;
using testing::rigid_transform;
using testing::smooth_deform;

struct Stack {
  std::vector<MatrixX3d> shapes;
  std::vector<float> data;
  void add(const MatrixX3d& X) {
    shapes.push_back(X.cast<float>().cast<double>());
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      for (int c = 0; c < 3; ++c) data.push_back(static_cast<float>(X(i, c)));
    }
  }
  ShapeStackView view() const {
    return {data.data(), static_cast<std::int64_t>(shapes.size()),
            shapes.empty() ? 0 : shapes[0].rows()};
  }
};

double reference_score(const MatrixX3d& p, const MatrixX3d& q, const Adjacency& adj, double p_c,
                       FitMode mode) {
  FitRotationsOptions opt;
  opt.mode = mode;
  Eigen::VectorXd r;
  fit_rotations_reference(p, q, adj, opt, nullptr, &r);
  std::vector<double> v(r.data(), r.data() + r.size());
  std::sort(v.begin(), v.end());
  const auto n = static_cast<std::int64_t>(v.size());
  const std::int64_t k =
      std::clamp<std::int64_t>(static_cast<std::int64_t>(std::ceil(p_c * n / 100.0 - 1e-9)), 1, n);
  return v[k - 1];
}

class RDeform : public ::testing::Test {
 protected:
  void SetUp() override {
    mesh_ = icosphere(7);  // 492 vertices
    adj_ = adjacency(mesh_.F, static_cast<Index>(mesh_.V.rows()));
    std::mt19937_64 rng(21);
    for (int t = 0; t < 5; ++t) ref_.add(smooth_deform(mesh_.V, rng, 0.3));
  }
  TriMesh mesh_;
  Adjacency adj_;
  Stack ref_;
};

TEST_F(RDeform, RigidCopiesScoreZero) {
  std::mt19937_64 rng(22);
  Stack shapes;
  std::vector<std::vector<Index>> closest;
  for (int b = 0; b < 5; ++b) {
    shapes.add(
        rigid_transform(ref_.shapes[4 - b], random_rotation(rng), Eigen::RowVector3d(1, 0, 0)));
    closest.push_back({4 - b});
  }
  const std::vector<float> s = r_deform(shapes.view(), ref_.view(), closest, adj_);
  for (float x : s) EXPECT_LE(x, 1e-5f);
}

TEST_F(RDeform, MatchesReferenceForEveryMode) {
  std::mt19937_64 rng(23);
  Stack shapes;
  std::vector<std::vector<Index>> closest;
  for (int b = 0; b < 7; ++b) {
    shapes.add(smooth_deform(mesh_.V, rng, 0.3));
    closest.push_back({b % 5, (b + 2) % 5, (b + 3) % 5});
  }
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    for (int top_k : {1, 3}) {
      for (double p_c : {50.0, 80.0, 100.0}) {
        RDeformOptions opt;
        opt.mode = mode;
        opt.top_k = top_k;
        opt.p_c = p_c;
        const std::vector<float> s = r_deform(shapes.view(), ref_.view(), closest, adj_, opt);
        ASSERT_EQ(s.size(), 7u);
        for (int b = 0; b < 7; ++b) {
          double want = 0;
          for (int k = 0; k < top_k; ++k) {
            want += reference_score(shapes.shapes[b], ref_.shapes[closest[b][k]], adj_, p_c, mode);
          }
          want /= top_k;
          EXPECT_NEAR(s[b], want, 1e-5 * want + 1e-7)
              << "mode " << static_cast<int>(mode) << " top_k " << top_k << " p_c " << p_c;
        }
      }
    }
  }
}

TEST_F(RDeform, GrowsWithDeformation) {
  Stack shapes;
  std::vector<std::vector<Index>> closest;
  for (double amp : {0.01, 0.05, 0.2, 0.5}) {
    std::mt19937_64 rng(24);  // same waves, growing amplitude
    shapes.add(smooth_deform(mesh_.V, rng, amp, 5, false));
    closest.push_back({0});
  }
  Stack base;
  base.add(mesh_.V);
  const std::vector<float> s = r_deform(shapes.view(), base.view(), closest, adj_);
  for (int b = 1; b < 4; ++b) EXPECT_GT(s[b], s[b - 1]);
}

TEST_F(RDeform, RejectsBadInput) {
  Stack shapes;
  shapes.add(mesh_.V);
  RDeformOptions opt;
  EXPECT_THROW(r_deform(shapes.view(), ref_.view(), {}, adj_), InputError);
  EXPECT_THROW(r_deform(shapes.view(), ref_.view(), {{9}}, adj_), InputError);
  opt.top_k = 2;
  EXPECT_THROW(r_deform(shapes.view(), ref_.view(), {{0}}, adj_, opt), InputError);
  opt.top_k = 0;
  EXPECT_THROW(r_deform(shapes.view(), ref_.view(), {{0}}, adj_, opt), InputError);
  opt.top_k = 1;
  opt.p_c = 101;
  EXPECT_THROW(r_deform(shapes.view(), ref_.view(), {{0}}, adj_, opt), InputError);
}

}  // namespace
}  // namespace arapd::geometry
