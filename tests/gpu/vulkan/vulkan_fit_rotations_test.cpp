// The Vulkan fit_rotations kernel (shaders/fit_rotations.comp via gpu/vulkan/vulkan_backend.h)
// against the cpu backend, on icospheres and smooth deformations of them, in every mode. Skipped
// with a message only where no Vulkan device exists at all (lavapipe counts).
//
// Tolerance: both run the same float32 algorithm (ring sums in float, the SVD of
// geometry/kernels/svd3x3.cpp, the residual evaluated directly), but summation order, FMA
// contraction and the device's float rounding differ, so results differ by float32 rounding
// amplified by the SVD. With l_i = (sum_j |dp|^2 + |dq|^2)^(1/2) the ring scale
// (geometry/kernels/fit_rotations.h; the cpu path is within 1e-5 l_i of double), we allow
//   |r_vulkan - r_cpu| <= 2e-5 l_i        (every mode)
//   max |map_vulkan - map_cpu| <= 1e-4    (rigid and similarity; maps are O(1) here)
// Affine maps are checked only through their residuals (their entries scale with 1 / sigma(C)).

#include "gpu/backend.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "geometry/core/error.h"
#include "geometry/core/random_shapes.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/cpu/cpu_backend.h"
#if ARAPD_WITH_VULKAN
#include "gpu/vulkan/vulkan_backend.h"
#include "gpu/vulkan_test.h"
#endif

namespace arapd::gpu {
namespace {

using geometry::Adjacency;
using geometry::FitMode;
using geometry::FitRotationsOptions;
using geometry::Index;
using geometry::MatrixX3d;
using geometry::ShapeStackView;

struct Stack {
  std::vector<float> data;
  std::int64_t shapes = 0;
  std::int64_t points = 0;
  ShapeStackView view() const { return {data.data(), shapes, points}; }
  void push(const MatrixX3d& X) {
    points = X.rows();
    ++shapes;
    for (Index i = 0; i < X.rows(); ++i) {
      for (int c = 0; c < 3; ++c) data.push_back(static_cast<float>(X(i, c)));
    }
  }
  Eigen::Vector3d at(std::int64_t s, Index i) const {
    const float* p = data.data() + 3 * (s * points + i);
    return {p[0], p[1], p[2]};
  }
};

struct Mesh {
  MatrixX3d V;
  Adjacency adj;
};

Mesh sphere(int frequency) {
  const geometry::TriMesh m = geometry::icosphere(frequency);
  return {m.V, geometry::adjacency(m.F, static_cast<Index>(m.V.rows()))};
}

// l_i of pair b at vertex i.
double ring_scale(const Stack& P, const Stack& Q, std::int64_t b, Index q, const Adjacency& adj,
                  Index i) {
  double s = 0;
  for (const Index* j = adj.begin(i); j != adj.end(i); ++j) {
    s += (P.at(b, i) - P.at(b, *j)).squaredNorm() + (Q.at(q, i) - Q.at(q, *j)).squaredNorm();
  }
  return std::sqrt(s);
}

const char* mode_name(FitMode m) {
  switch (m) {
    case FitMode::kRigid:
      return "rigid";
    case FitMode::kSimilarity:
      return "similarity";
    case FitMode::kAffine:
      return "affine";
  }
  return "?";
}

class VulkanFitRotations : public testing::VulkanFixture {
 protected:
  // Runs both backends on (P, Q, pairs) and checks the tolerances above.
  void expect_match(const Stack& P, const Stack& Q, const std::vector<Index>& pairs,
                    const Adjacency& adj, FitMode mode, const std::string& what,
                    Backend* backend = nullptr) {
    if (!backend) backend = vulkan_.get();
    FitRotationsOptions options;
    options.mode = mode;
    const std::size_t items = static_cast<std::size_t>(P.shapes * P.points);
    std::vector<float> want_maps(9 * items), want_res(items), got_maps(9 * items, -7.f),
        got_res(items, -7.f);
    cpu_.fit_rotations(P.view(), Q.view(), pairs, adj, options, want_maps.data(), want_res.data());
    backend->fit_rotations(P.view(), Q.view(), pairs, adj, options, got_maps.data(),
                           got_res.data());
    int failures = 0;
    double worst_res = 0, worst_map = 0;
    for (std::int64_t b = 0; b < P.shapes; ++b) {
      for (Index i = 0; i < P.points; ++i) {
        const std::size_t k = static_cast<std::size_t>(b * P.points + i);
        const double l = ring_scale(P, Q, b, pairs[static_cast<std::size_t>(b)], adj, i);
        const double dr = std::abs(double(got_res[k]) - want_res[k]);
        worst_res = std::max(worst_res, dr / std::max(l, 1e-30));
        bool ok = dr <= 2e-5 * l + 1e-30;
        if (mode != FitMode::kAffine) {
          for (int e = 0; e < 9; ++e) {
            const double dm = std::abs(double(got_maps[9 * k + e]) - want_maps[9 * k + e]);
            worst_map = std::max(worst_map, dm);
            ok = ok && dm <= 1e-4;
          }
        }
        if (!ok && failures++ < 5) {
          ADD_FAILURE() << what << " " << mode_name(mode) << ": pair " << b << " vertex " << i
                        << ": residual " << got_res[k] << " vs cpu " << want_res[k]
                        << " (l_i = " << l << "), map[0] " << got_maps[9 * k] << " vs "
                        << want_maps[9 * k];
        }
      }
    }
    EXPECT_EQ(failures, 0) << what << " " << mode_name(mode) << ": worst residual error "
                           << worst_res << " l_i, worst map entry error " << worst_map;
  }
};

// A Q set of 5 smooth deformations of the sphere and `count` P shapes (more deformations).
void make_problem(const Mesh& m, std::int64_t count, std::uint64_t seed, Stack& P, Stack& Q,
                  std::vector<Index>& pairs) {
  std::mt19937_64 rng(seed);
  for (int t = 0; t < 5; ++t) Q.push(geometry::smooth_deform(m.V, rng));
  for (std::int64_t b = 0; b < count; ++b) P.push(geometry::smooth_deform(m.V, rng, 0.1));
  std::uniform_int_distribution<Index> pick(0, 4);
  pairs.resize(static_cast<std::size_t>(count));
  for (Index& p : pairs) p = pick(rng);
}

TEST_F(VulkanFitRotations, MatchesCpuOnDeformedIcospheres) {
  std::uint64_t seed = 1;
  for (int frequency : {1, 3, 10}) {
    const Mesh m = sphere(frequency);
    for (std::int64_t count : {1, 7, 30}) {
      Stack P, Q;
      std::vector<Index> pairs;
      make_problem(m, count, seed++, P, Q, pairs);
      for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
        expect_match(
            P, Q, pairs, m.adj, mode,
            "icosphere(" + std::to_string(frequency) + "), " + std::to_string(count) + " pairs");
      }
    }
  }
}

#if ARAPD_WITH_VULKAN
TEST_F(VulkanFitRotations, ChunkedDispatchesMatch) {
  VulkanBackendOptions options;
  options.max_fit_items_per_dispatch = 37;  // chunks cross pair boundaries
  VulkanBackend chunked(options);
  const Mesh m = sphere(3);
  Stack P, Q;
  std::vector<Index> pairs;
  make_problem(m, 7, 99, P, Q, pairs);
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    expect_match(P, Q, pairs, m.adj, mode, "chunked", &chunked);
  }
}
#endif

// Points views smaller than the device's maxTexelBufferElements: pairs go in groups, each with
// its P shapes and the distinct Q shapes they name.
TEST_F(VulkanFitRotations, PointGroupsMatch) {
  const Mesh m = sphere(2);
  const std::int64_t n = m.V.rows();
  Stack P, Q;
  std::vector<Index> pairs;
  make_problem(m, 11, 5, P, Q, pairs);
  for (std::int64_t shapes : {2, 3, 5}) {
    VulkanBackendOptions options;
    options.max_fit_texels = shapes * n;
    options.max_fit_items_per_dispatch = 101;  // dispatches within groups, across pairs
    VulkanBackend grouped(options);
    for (FitMode mode : {FitMode::kRigid, FitMode::kAffine}) {
      expect_match(P, Q, pairs, m.adj, mode, "groups of " + std::to_string(shapes) + " shapes",
                   &grouped);
    }
  }
  VulkanBackendOptions options;
  options.max_fit_texels = 2 * n - 1;  // not even one pair fits
  VulkanBackend tiny(options);
  std::vector<float> res(static_cast<std::size_t>(P.shapes * n));
  EXPECT_THROW(tiny.fit_rotations(P.view(), Q.view(), pairs, m.adj, {}, nullptr, res.data()),
               geometry::InputError);
}

TEST_F(VulkanFitRotations, RigidMotionIsRecoveredWithZeroResidual) {
  const Mesh m = sphere(3);
  std::mt19937_64 rng(5);
  const Eigen::Matrix3d R = geometry::random_rotation(rng);
  const MatrixX3d Pd = geometry::smooth_deform(m.V, rng);
  MatrixX3d Qd = (Pd * R.transpose()).rowwise() + Eigen::RowVector3d(0.3, -1.0, 2.0);
  Stack P, Q;
  P.push(Pd);
  Q.push(Qd);
  const std::size_t n = static_cast<std::size_t>(Pd.rows());
  std::vector<float> maps(9 * n), res(n);
  vulkan_->fit_rotations(P.view(), Q.view(), {0}, m.adj, {}, maps.data(), res.data());
  for (std::size_t i = 0; i < n; ++i) {
    const double l = ring_scale(P, Q, 0, 0, m.adj, static_cast<Index>(i));
    EXPECT_LE(res[i], 2e-5 * l) << "vertex " << i;
    const Eigen::Matrix3d A =
        Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(maps.data() + 9 * i)
            .cast<double>();
    EXPECT_LE((A - R).cwiseAbs().maxCoeff(), 1e-4) << "vertex " << i;
    EXPECT_NEAR(A.determinant(), 1.0, 1e-4) << "vertex " << i;
  }
}

TEST_F(VulkanFitRotations, ReflectionStillGivesProperRotations) {
  const Mesh m = sphere(3);
  std::mt19937_64 rng(6);
  const MatrixX3d Pd = geometry::smooth_deform(m.V, rng);
  MatrixX3d Qd = Pd;
  Qd.col(0) *= -1.0;  // mirror: the best fit is a reflection, which a rotation cannot be
  Stack P, Q;
  P.push(Pd);
  Q.push(Qd);
  const std::size_t n = static_cast<std::size_t>(Pd.rows());
  std::vector<float> maps(9 * n), res(n);
  vulkan_->fit_rotations(P.view(), Q.view(), {0}, m.adj, {}, maps.data(), res.data());
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Matrix3d A =
        Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(maps.data() + 9 * i)
            .cast<double>();
    EXPECT_NEAR(A.determinant(), 1.0, 1e-4) << "vertex " << i;
    EXPECT_LE((A * A.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-4)
        << "vertex " << i;
  }
  expect_match(P, Q, {0}, m.adj, FitMode::kRigid, "mirrored");
}

// Degenerate rings (geometry/kernels/fit_rotations.h): a star whose leaves have one neighbour each,
// and an isolated vertex. Residuals must match the cpu; the map of a one-neighbour ring is free
// about the edge, so only its determinant is checked; the isolated vertex gets the cpu's map
// exactly.
TEST_F(VulkanFitRotations, DegenerateRingsMatchCpu) {
  Adjacency adj;
  adj.offsets = {0, 3, 4, 5, 6, 6};
  adj.neighbors = {1, 2, 3, 0, 0, 0};
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g;
  MatrixX3d Pd(5, 3), Qd(5, 3);
  for (Index i = 0; i < 5; ++i) {
    for (int c = 0; c < 3; ++c) {
      Pd(i, c) = g(rng);
      Qd(i, c) = g(rng);
    }
  }
  Stack P, Q;
  P.push(Pd);
  Q.push(Qd);
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    FitRotationsOptions options;
    options.mode = mode;
    std::vector<float> want_maps(45), want_res(5), got_maps(45), got_res(5);
    cpu_.fit_rotations(P.view(), Q.view(), {0}, adj, options, want_maps.data(), want_res.data());
    vulkan_->fit_rotations(P.view(), Q.view(), {0}, adj, options, got_maps.data(), got_res.data());
    for (Index i = 0; i < 5; ++i) {
      const double l = ring_scale(P, Q, 0, 0, adj, i);
      EXPECT_NEAR(got_res[i], want_res[i], 2e-5 * l + 1e-30) << mode_name(mode) << " " << i;
      const Eigen::Matrix3d A =
          Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>>(got_maps.data() + 9 * i)
              .cast<double>();
      if (mode == FitMode::kRigid) {
        EXPECT_NEAR(A.determinant(), 1.0, 1e-4) << i;
      }
    }
    for (int e = 0; e < 9; ++e) {
      EXPECT_EQ(got_maps[36 + e], want_maps[36 + e]) << mode_name(mode) << " isolated, " << e;
    }
  }
}

// Rings of valence 0 and 5 to 20: the shader keeps the first 8 neighbours in registers and reads
// longer rings again from memory (rows of four, padded), so valences 4, 8, 12, 16 and those
// around them are the edges of that split. (Valences 1 to 3 leave the map free or fit it exactly,
// down to rounding, and 4 random edges can leave C ill-conditioned for kAffine, see
// geometry/kernels/fit_rotations.h; DegenerateRingsMatchCpu covers the small rings.) Neighbours are
// random (the ring need not be symmetric); Q is a rotation of P plus noise, three P shapes
// against two Q shapes.
TEST_F(VulkanFitRotations, RingsOfEveryValenceMatchCpu) {
  const Index n = 61;
  std::mt19937_64 rng(12);
  Adjacency adj;
  adj.offsets = {0};
  std::uniform_int_distribution<Index> pick(0, n - 1);
  for (Index i = 0; i < n; ++i) {
    // 0, or 3..20 (a ring of 1 or 2 edges has no unique rotation); the two own rows hold 6
    // neighbours, the rest go in rows of 4.
    const Index valence = i % 19 == 0 ? 0 : 2 + i % 19;
    for (Index k = 0; k < valence; ++k) {
      Index j = pick(rng);
      while (j == i) j = pick(rng);
      adj.neighbors.push_back(j);
    }
    adj.offsets.push_back(static_cast<Index>(adj.neighbors.size()));
  }
  std::normal_distribution<double> g;
  Stack P, Q;
  for (int s = 0; s < 3; ++s) {
    MatrixX3d X(n, 3);
    for (Index i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) X(i, c) = g(rng);
    }
    P.push(X);
  }
  for (int t = 0; t < 2; ++t) {
    const Eigen::Matrix3d R = geometry::random_rotation(rng);
    MatrixX3d X(n, 3);
    for (Index i = 0; i < n; ++i) {
      const Eigen::Vector3d p = P.at(t, i);
      const Eigen::Vector3d q = R * p;
      for (int c = 0; c < 3; ++c) X(i, c) = q(c) + 0.2 * g(rng);
    }
    Q.push(X);
  }
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    expect_match(P, Q, {0, 1, 0}, adj, mode, "valences 0, 3..20");
  }
}

TEST_F(VulkanFitRotations, NullOutputsAreHandledAsOnTheCpu) {
  const Mesh m = sphere(3);
  Stack P, Q;
  std::vector<Index> pairs;
  make_problem(m, 7, 7, P, Q, pairs);
  const std::size_t items = static_cast<std::size_t>(P.shapes * P.points);
  std::vector<float> maps(9 * items), res(items), only_maps(9 * items), only_res(items);
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    FitRotationsOptions options;
    options.mode = mode;
    vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, options, maps.data(), res.data());
    vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, options, only_maps.data(), nullptr);
    vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, options, nullptr, only_res.data());
    EXPECT_EQ(only_maps, maps) << mode_name(mode);
    EXPECT_EQ(only_res, res) << mode_name(mode);
    EXPECT_NO_THROW(
        vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, options, nullptr, nullptr));
  }
  // Empty batches write nothing and do not throw (as on the cpu).
  EXPECT_NO_THROW(vulkan_->fit_rotations(ShapeStackView{nullptr, 0, P.points}, Q.view(), {}, m.adj,
                                         {}, maps.data(), res.data()));
}

TEST_F(VulkanFitRotations, BadArgumentsThrowTheCpuErrorKind) {
  const Mesh m = sphere(1);
  Stack P, Q;
  std::vector<Index> pairs;
  make_problem(m, 2, 8, P, Q, pairs);
  std::vector<float> maps(9 * 2 * P.points), res(2 * P.points);
  std::vector<Backend*> backends = {&cpu_, vulkan_.get()};
  for (Backend* be : backends) {
    const auto call = [&](const std::vector<Index>& pr, const Adjacency& adj,
                          FitRotationsOptions o) {
      be->fit_rotations(P.view(), Q.view(), pr, adj, o, maps.data(), res.data());
    };
    EXPECT_THROW(call({0, 5}, m.adj, {}), geometry::InputError) << be->name();
    EXPECT_THROW(call({-1, 0}, m.adj, {}), geometry::InputError) << be->name();
    EXPECT_THROW(call({0}, m.adj, {}), geometry::InputError) << be->name();
    EXPECT_THROW(call(pairs, sphere(3).adj, {}), geometry::InputError) << be->name();
    FitRotationsOptions bad;
    bad.mode = FitMode::kAffine;
    bad.affine_rcond = 1.5;
    EXPECT_THROW(call(pairs, m.adj, bad), geometry::InputError) << be->name();
  }
}

TEST_F(VulkanFitRotations, RepeatedCallsReuseBuffers) {
  const Mesh m = sphere(3);
  Stack P, Q;
  std::vector<Index> pairs;
  make_problem(m, 7, 9, P, Q, pairs);
  const std::size_t items = static_cast<std::size_t>(P.shapes * P.points);
  std::vector<float> maps(9 * items), res(items);
  vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, {}, maps.data(), res.data());
  const std::int64_t after_first = vulkan_->device_allocations();
  for (int k = 0; k < 3; ++k) {
    vulkan_->fit_rotations(P.view(), Q.view(), pairs, m.adj, {}, maps.data(), res.data());
  }
  EXPECT_EQ(vulkan_->device_allocations(), after_first);
}

}  // namespace
}  // namespace arapd::gpu
