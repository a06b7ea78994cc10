// The cuda backend (gpu/cuda/cuda_backend.h, kernels in gpu/cuda/*.cu) against the cpu backend, on
// fresh random inputs of awkward sizes (1, 7, 1000+, not multiples of the block sizes), for all
// four kernel families, the device-pointer entry points and the buffer pool. Every test that
// needs a device skips with "no usable CUDA device: <reason>" where make_backend(kCuda) throws:
// in builds without CUDA (ARAPD_WITH_CUDA=OFF) and on machines without an NVIDIA driver or GPU,
// such as CI, which compiles the kernels but cannot run them.
//
// Tolerances (the vulkan bounds, gpu/vulkan/*_op.h): percentile bit-exact; marching cubes F
// identical and V within 1e-12 relative (computed alike in double, unfused); fit_rotations
// residuals within 2e-5 l_i (l_i the ring scale) and rigid/similarity maps within 1e-4;
// chamfer/hausdorff within a relative 2e-6 of each distance.

#include "gpu/make_backend.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "geometry/core/error.h"
#include "geometry/core/random_shapes.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/cpu/cpu_backend.h"
#include "gpu/list_cuda_devices.h"
#if ARAPD_WITH_CUDA
#include <cuda_runtime_api.h>

#include "gpu/cuda/cuda_backend.h"
#endif

namespace arapd::gpu {
namespace {

using geometry::Adjacency;
using geometry::FitMode;
using geometry::Index;
using geometry::MatrixX3d;
using geometry::ShapeStackView;

constexpr float kInf = std::numeric_limits<float>::infinity();

TEST(CudaBackendKind, ParsesCuda) {
  EXPECT_EQ(parse_backend_kind("cuda"), BackendKind::kCuda);
  EXPECT_STREQ(backend_kind_name(BackendKind::kCuda), "cuda");
}

// The branch the environment implies: where list_cuda_devices lists a device the backend is made
// (a listed device this build has no kernels for is a build to fix: CMAKE_CUDA_ARCHITECTURES);
// where it lists none, make_backend throws "no usable CUDA device (<the reason it gives>)".
TEST(CudaMakeBackend, WorksExactlyWhereADeviceIsListed) {
  std::string why;
  const std::vector<CudaDeviceInfo> devices = list_cuda_devices(&why);
  if (!devices.empty()) {
    const auto backend = make_backend(BackendKind::kCuda);
    EXPECT_EQ(backend->name(), "cuda");
    EXPECT_FALSE(backend->device_name().empty());
    EXPECT_NE(backend->selection_message().find("cuda"), std::string::npos);
    std::printf("[ cuda     ] %s\n", backend->selection_message().c_str());
    return;
  }
  try {
    make_backend(BackendKind::kCuda);
    FAIL() << "made a cuda backend where list_cuda_devices lists none (" << why << ")";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("no usable CUDA device (" + why), std::string::npos) << what;
#if !ARAPD_WITH_CUDA
    EXPECT_NE(what.find("ARAPD_WITH_CUDA=OFF"), std::string::npos) << what;
#endif
    std::printf("[ cuda     ] %s\n", what.c_str());
  }
}

TEST(CudaMakeBackend, ListCudaDevicesSaysWhyWhenEmpty) {
  std::string why;
  const std::vector<CudaDeviceInfo> devices = list_cuda_devices(&why);
  if (devices.empty()) {
    EXPECT_FALSE(why.empty());
  } else {
    for (const auto& d : devices) EXPECT_FALSE(d.name.empty());
  }
}

class CudaFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    try {
      cuda_ = make_backend(BackendKind::kCuda);
    } catch (const std::runtime_error& e) {
      GTEST_SKIP() << "no usable CUDA device: " << e.what();
    }
  }

  CpuBackend cpu_;
  std::unique_ptr<Backend> cuda_;
};

// ---- percentile -------------------------------------------------------------------------------

std::uint32_t bits(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

float from_bits(std::uint32_t u) {
  float x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

// Rows mixing continuous values, ties, +-inf, NaNs of several payloads and both zeros.
std::vector<float> awkward_rows(std::int64_t rows, std::int64_t cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::uniform_real_distribution<double> coin(0.0, 1.0);
  std::uniform_int_distribution<int> kind(0, 7);
  const float specials[] = {kInf,
                            -kInf,
                            std::numeric_limits<float>::quiet_NaN(),
                            from_bits(0xffc00001u),
                            from_bits(0x7f800001u),
                            0.0f,
                            -0.0f,
                            std::numeric_limits<float>::denorm_min()};
  std::vector<float> v(static_cast<std::size_t>(rows * cols));
  for (float& x : v) {
    const double c = coin(rng);
    x = c < 0.15 ? specials[kind(rng)] : c < 0.45 ? std::round(u(rng)) : u(rng);
  }
  return v;
}

using CudaPercentile = CudaFixture;

TEST_F(CudaPercentile, BitIdenticalToCpuOnAwkwardRows) {
  struct Size {
    std::int64_t rows, cols;
  };
  std::uint64_t seed = 1;
  for (const Size s :
       {Size{1, 1}, Size{7, 7}, Size{3, 1000}, Size{1001, 257}, Size{5, 6890}, Size{2, 4099}}) {
    const std::vector<float> v = awkward_rows(s.rows, s.cols, seed++);
    for (double p : {0.0, 0.5, 33.3, 50.0, 80.0, 99.9, 100.0}) {
      std::vector<float> want(s.rows), got(s.rows, from_bits(0xdeadbeefu));
      cpu_.percentile(v.data(), s.rows, s.cols, p, want.data());
      cuda_->percentile(v.data(), s.rows, s.cols, p, got.data());
      for (std::int64_t r = 0; r < s.rows; ++r) {
        ASSERT_EQ(bits(got[r]), bits(want[r])) << s.rows << "x" << s.cols << " p=" << p << " row "
                                               << r << ": " << got[r] << " vs " << want[r];
      }
    }
  }
}

TEST_F(CudaPercentile, BadArgumentsThrowTheCpuErrorKind) {
  const std::vector<float> v(10, 1.0f);
  float out[2];
  for (Backend* be : {static_cast<Backend*>(&cpu_), cuda_.get()}) {
    EXPECT_THROW(be->percentile(v.data(), 2, 5, -1.0, out), geometry::InputError) << be->name();
    EXPECT_THROW(be->percentile(v.data(), 2, 5, 100.5, out), geometry::InputError) << be->name();
    EXPECT_THROW(be->percentile(v.data(), 2, 0, 50.0, out), geometry::InputError) << be->name();
    EXPECT_NO_THROW(be->percentile(v.data(), 0, 5, 50.0, out)) << be->name();
  }
}

// ---- fit_rotations ----------------------------------------------------------------------------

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

double ring_scale(const Stack& P, const Stack& Q, std::int64_t b, Index q, const Adjacency& adj,
                  Index i) {
  double s = 0;
  for (const Index* j = adj.begin(i); j != adj.end(i); ++j) {
    s += (P.at(b, i) - P.at(b, *j)).squaredNorm() + (Q.at(q, i) - Q.at(q, *j)).squaredNorm();
  }
  return std::sqrt(s);
}

class CudaFitRotations : public CudaFixture {
 protected:
  void expect_match(const Stack& P, const Stack& Q, const std::vector<Index>& pairs,
                    const Adjacency& adj, FitMode mode, const std::string& what) {
    geometry::FitRotationsOptions options;
    options.mode = mode;
    const std::size_t items = static_cast<std::size_t>(P.shapes * P.points);
    std::vector<float> want_maps(9 * items), want_res(items), got_maps(9 * items, -7.f),
        got_res(items, -7.f);
    cpu_.fit_rotations(P.view(), Q.view(), pairs, adj, options, want_maps.data(), want_res.data());
    cuda_->fit_rotations(P.view(), Q.view(), pairs, adj, options, got_maps.data(), got_res.data());
    int failures = 0;
    for (std::int64_t b = 0; b < P.shapes; ++b) {
      for (Index i = 0; i < P.points; ++i) {
        const std::size_t k = static_cast<std::size_t>(b * P.points + i);
        const double l = ring_scale(P, Q, b, pairs[static_cast<std::size_t>(b)], adj, i);
        bool ok = std::abs(double(got_res[k]) - want_res[k]) <= 2e-5 * l + 1e-30;
        if (mode != FitMode::kAffine) {
          for (int e = 0; e < 9; ++e) {
            ok = ok && std::abs(double(got_maps[9 * k + e]) - want_maps[9 * k + e]) <= 1e-4;
          }
        }
        if (!ok && ++failures <= 5) {
          ADD_FAILURE() << what << " pair " << b << " vertex " << i << ": r " << got_res[k]
                        << " vs " << want_res[k] << " (l_i " << l << ")";
        }
      }
    }
    EXPECT_EQ(failures, 0) << what;
  }
};

TEST_F(CudaFitRotations, MatchesCpuOnDeformedIcospheresInEveryMode) {
  std::mt19937_64 rng(3);
  for (int frequency : {1, 3, 10}) {  // 12, 92 and 1002 vertices
    const geometry::TriMesh m = geometry::icosphere(frequency);
    const Adjacency adj = geometry::adjacency(m.F, static_cast<Index>(m.V.rows()));
    Stack P, Q;
    for (int t = 0; t < 5; ++t) Q.push(geometry::smooth_deform(m.V, rng));
    const int count = frequency == 10 ? 7 : 1;
    std::vector<Index> pairs;
    for (int b = 0; b < count; ++b) {
      P.push(geometry::smooth_deform(m.V, rng, 0.1));
      pairs.push_back((3 * b + 1) % 5);
    }
    for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
      expect_match(P, Q, pairs, adj, mode, "frequency " + std::to_string(frequency));
    }
  }
}

TEST_F(CudaFitRotations, DegenerateAndIsolatedVerticesMatchCpu) {
  // 7 vertices: two triangles sharing vertex 2, vertices 5 and 6 isolated.
  geometry::MatrixX3i F(2, 3);
  F << 0, 1, 2, 2, 3, 4;
  const Adjacency adj = geometry::adjacency(F, 7);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  Stack P, Q;
  MatrixX3d X(7, 3);
  for (int s = 0; s < 2; ++s) {
    for (Index i = 0; i < 7; ++i) X.row(i) << g(rng), g(rng), g(rng);
    P.push(X);
    for (Index i = 0; i < 7; ++i) X.row(i) << g(rng), g(rng), g(rng);
    Q.push(X);
  }
  for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
    expect_match(P, Q, {1, 0}, adj, mode, "degenerate rings");
  }
}

TEST_F(CudaFitRotations, BadArgumentsThrowTheCpuErrorKind) {
  const geometry::TriMesh m = geometry::icosphere(1);
  const Adjacency adj = geometry::adjacency(m.F, static_cast<Index>(m.V.rows()));
  Stack P, Q;
  P.push(m.V);
  Q.push(m.V);
  std::vector<float> r(static_cast<std::size_t>(m.V.rows()));
  for (Backend* be : {static_cast<Backend*>(&cpu_), cuda_.get()}) {
    EXPECT_THROW(be->fit_rotations(P.view(), Q.view(), {1}, adj, {}, nullptr, r.data()),
                 geometry::InputError);
    EXPECT_THROW(be->fit_rotations(P.view(), Q.view(), {}, adj, {}, nullptr, r.data()),
                 geometry::InputError);
  }
}

// ---- marching_cubes ---------------------------------------------------------------------------

geometry::ScalarGrid random_grid(Index nx, Index ny, Index nz, std::mt19937_64& rng,
                                 bool with_iso_samples) {
  geometry::GridBox box;
  box.origin << -0.3, 1.25, 7.0;
  box.spacing << 0.1, 0.037, 0.25;
  geometry::ScalarGrid g(nx, ny, nz, box);
  std::normal_distribution<float> noise(0.0f, 0.3f);
  std::uniform_int_distribution<int> tie(0, 9);
  const double cx = nx / 2.0, cy = ny / 2.0, cz = nz / 2.0, r = std::min({nx, ny, nz}) / 3.0;
  for (Index i = 0; i < nx; ++i) {
    for (Index j = 0; j < ny; ++j) {
      for (Index k = 0; k < nz; ++k) {
        const double d = std::sqrt((i - cx) * (i - cx) + (j - cy) * (j - cy) + (k - cz) * (k - cz));
        float v = static_cast<float>(d - r) + noise(rng);
        if (with_iso_samples && tie(rng) == 0) v = 0.0f;  // samples exactly on the iso value
        g.at(i, j, k) = v;
      }
    }
  }
  return g;
}

void expect_same_mesh(const geometry::TriMesh& got, const geometry::TriMesh& want,
                      const std::string& what) {
  ASSERT_EQ(got.F.rows(), want.F.rows()) << what;
  ASSERT_EQ(got.V.rows(), want.V.rows()) << what;
  EXPECT_TRUE(got.F == want.F) << what;
  double worst = 0;
  for (Eigen::Index v = 0; v < want.V.rows(); ++v) {
    for (int c = 0; c < 3; ++c) {
      worst = std::max(worst, std::abs(got.V(v, c) - want.V(v, c)) / (1 + std::abs(want.V(v, c))));
    }
  }
  EXPECT_LE(worst, 1e-12) << what;
}

using CudaMarchingCubes = CudaFixture;

TEST_F(CudaMarchingCubes, IdenticalToCpuOnAwkwardGrids) {
  std::mt19937_64 rng(11);
  struct Size {
    Index nx, ny, nz;
  };
  for (const Size s : {Size{2, 2, 2}, Size{7, 5, 3}, Size{1, 9, 9}, Size{33, 17, 9},
                       Size{41, 40, 39}, Size{3, 129, 65}}) {
    for (bool ties : {false, true}) {
      const geometry::ScalarGrid g = random_grid(s.nx, s.ny, s.nz, rng, ties);
      for (float iso : {0.0f, 0.35f}) {
        const auto want = cpu_.marching_cubes({g.view()}, iso);
        const auto got = cuda_->marching_cubes({g.view()}, iso);
        ASSERT_EQ(got.size(), 1u);
        expect_same_mesh(got[0], want[0],
                         std::to_string(s.nx) + "x" + std::to_string(s.ny) + "x" +
                             std::to_string(s.nz) + (ties ? " with iso samples" : "") + " iso " +
                             std::to_string(iso));
      }
    }
  }
}

TEST_F(CudaMarchingCubes, BatchesAndErrorsMatchCpu) {
  std::mt19937_64 rng(12);
  const geometry::ScalarGrid a = random_grid(12, 11, 10, rng, false);
  const geometry::ScalarGrid b = random_grid(7, 9, 5, rng, true);
  const geometry::ScalarGrid empty(0, 0, 0);
  const auto want = cpu_.marching_cubes({a.view(), empty.view(), b.view()}, 0.0f);
  const auto got = cuda_->marching_cubes({a.view(), empty.view(), b.view()}, 0.0f);
  ASSERT_EQ(got.size(), 3u);
  for (int s = 0; s < 3; ++s) expect_same_mesh(got[s], want[s], "batch grid " + std::to_string(s));

  geometry::ScalarGrid bad = b;
  bad.at(3, 4, 2) = std::numeric_limits<float>::quiet_NaN();
  bad.at(5, 1, 0) = kInf;
  std::string cpu_what, cuda_what;
  try {
    cpu_.marching_cubes({a.view(), bad.view()}, 0.0f);
  } catch (const geometry::InputError& e) {
    cpu_what = e.what();
  }
  try {
    cuda_->marching_cubes({a.view(), bad.view()}, 0.0f);
  } catch (const geometry::InputError& e) {
    cuda_what = e.what();
  }
  EXPECT_FALSE(cpu_what.empty());
  EXPECT_EQ(cuda_what, cpu_what);
  EXPECT_THROW(cuda_->marching_cubes({a.view()}, kInf), geometry::InputError);
}

// ---- chamfer_hausdorff ------------------------------------------------------------------------

std::vector<float> random_stack(std::int64_t shapes, std::int64_t n, std::mt19937_64& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> v(static_cast<std::size_t>(3 * shapes * n));
  for (float& x : v) x = g(rng);
  return v;
}

void expect_near_rel(double got, double want, const std::string& what) {
  EXPECT_LE(std::abs(got - want), 2e-6 * std::abs(want) + 1e-12)
      << what << ": " << got << " vs " << want;
}

using CudaChamfer = CudaFixture;

TEST_F(CudaChamfer, PairsMatchCpuOnAwkwardSizes) {
  std::mt19937_64 rng(21);
  struct Size {
    std::int64_t na, nb;
  };
  for (const Size s :
       {Size{1, 1}, Size{7, 1}, Size{1, 7}, Size{1000, 7}, Size{257, 1025}, Size{2048, 2049}}) {
    const std::vector<float> A = random_stack(3, s.na, rng), B = random_stack(2, s.nb, rng);
    const ShapeStackView a{A.data(), 3, s.na}, b{B.data(), 2, s.nb};
    const std::vector<geometry::ShapePair> pairs = {{0, 0}, {2, 1}, {1, 1}, {2, 1}};
    const auto want = cpu_.chamfer_hausdorff(a, b, pairs);
    const auto got = cuda_->chamfer_hausdorff(a, b, pairs);
    ASSERT_EQ(got.size(), want.size());
    const std::string what = std::to_string(s.na) + " vs " + std::to_string(s.nb);
    for (std::size_t k = 0; k < want.size(); ++k) {
      expect_near_rel(got[k].mean_a_to_b, want[k].mean_a_to_b, what + " mean_a_to_b");
      expect_near_rel(got[k].mean_b_to_a, want[k].mean_b_to_a, what + " mean_b_to_a");
      expect_near_rel(got[k].mean_sq_a_to_b, want[k].mean_sq_a_to_b, what + " mean_sq_a_to_b");
      expect_near_rel(got[k].mean_sq_b_to_a, want[k].mean_sq_b_to_a, what + " mean_sq_b_to_a");
      expect_near_rel(got[k].hausdorff, want[k].hausdorff, what + " hausdorff");
      expect_near_rel(got[k].chamfer, want[k].chamfer, what + " chamfer");
      expect_near_rel(got[k].chamfer_squared, want[k].chamfer_squared, what + " chamfer_squared");
    }
  }
}

TEST_F(CudaChamfer, AllPairsMatrixMatchesCpu) {
  std::mt19937_64 rng(22);
  const std::vector<float> A = random_stack(7, 300, rng), B = random_stack(5, 129, rng);
  const ShapeStackView a{A.data(), 7, 300}, b{B.data(), 5, 129};
  for (geometry::ChamferMeasure m :
       {geometry::ChamferMeasure::kChamfer, geometry::ChamferMeasure::kChamferSquared,
        geometry::ChamferMeasure::kHausdorff}) {
    const geometry::RowMatrixXd want = cpu_.chamfer_hausdorff(a, b, m);
    const geometry::RowMatrixXd got = cuda_->chamfer_hausdorff(a, b, m);
    ASSERT_EQ(got.rows(), 7);
    ASSERT_EQ(got.cols(), 5);
    for (Eigen::Index r = 0; r < 7; ++r) {
      for (Eigen::Index c = 0; c < 5; ++c) expect_near_rel(got(r, c), want(r, c), "matrix entry");
    }
  }
}

// One collection against itself (same memory): only a < b on the device, mirrored, zero
// diagonal; equal to the full computation against a copy and close to the cpu backend.
TEST_F(CudaChamfer, AllPairsOfOneCollectionAreSymmetricWithZeroDiagonal) {
  std::mt19937_64 rng(24);
  const std::vector<float> A = random_stack(6, 211, rng), copy = A;
  const ShapeStackView a{A.data(), 6, 211}, c{copy.data(), 6, 211};
  for (geometry::ChamferMeasure m :
       {geometry::ChamferMeasure::kChamfer, geometry::ChamferMeasure::kChamferSquared,
        geometry::ChamferMeasure::kHausdorff}) {
    const geometry::RowMatrixXd want = cpu_.chamfer_hausdorff(a, a, m);
    const geometry::RowMatrixXd got = cuda_->chamfer_hausdorff(a, a, m);
    const geometry::RowMatrixXd full = cuda_->chamfer_hausdorff(a, c, m);
    for (Eigen::Index r = 0; r < 6; ++r) {
      EXPECT_EQ(got(r, r), 0.0);
      for (Eigen::Index k = 0; k < 6; ++k) {
        EXPECT_EQ(got(r, k), got(k, r));
        expect_near_rel(got(r, k), full(r, k), "against the full matrix");
        expect_near_rel(got(r, k), want(r, k), "matrix entry");
      }
    }
  }
}

TEST_F(CudaChamfer, BadInputsThrowTheCpuErrorKind) {
  std::mt19937_64 rng(23);
  std::vector<float> A = random_stack(2, 10, rng);
  const std::vector<float> B = random_stack(2, 10, rng);
  const ShapeStackView a{A.data(), 2, 10}, b{B.data(), 2, 10};
  EXPECT_THROW(cuda_->chamfer_hausdorff(a, b, {{2, 0}}), geometry::InputError);
  A[7] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(cuda_->chamfer_hausdorff(a, b, {{0, 0}}), geometry::InputError);
  EXPECT_THROW(cuda_->chamfer_hausdorff(a, b, geometry::ChamferMeasure::kChamfer),
               geometry::InputError);
}

// ---- the buffer pool --------------------------------------------------------------------------

using CudaBufferPool = CudaFixture;

TEST_F(CudaBufferPool, RepeatedCallsReuseDeviceBuffers) {
  std::mt19937_64 rng(31);
  const std::vector<float> v = awkward_rows(300, 1001, 1);
  std::vector<float> out(300);
  const geometry::TriMesh m = geometry::icosphere(4);
  const Adjacency adj = geometry::adjacency(m.F, static_cast<Index>(m.V.rows()));
  Stack P, Q;
  for (int s = 0; s < 3; ++s) P.push(geometry::smooth_deform(m.V, rng));
  Q.push(m.V);
  std::vector<float> maps(static_cast<std::size_t>(9 * 3 * m.V.rows())),
      res(static_cast<std::size_t>(3 * m.V.rows()));
  const geometry::ScalarGrid g = random_grid(20, 21, 22, rng, false);
  const std::vector<float> A = random_stack(4, 500, rng);
  const ShapeStackView a{A.data(), 4, 500};
  auto all = [&] {
    cuda_->percentile(v.data(), 300, 1001, 80.0, out.data());
    cuda_->fit_rotations(P.view(), Q.view(), {0, 0, 0}, adj, {}, maps.data(), res.data());
    cuda_->marching_cubes({g.view()}, 0.0f);
    cuda_->chamfer_hausdorff(a, a, {{0, 1}, {2, 3}});
    cuda_->chamfer_hausdorff(a, a, geometry::ChamferMeasure::kChamferSquared);
  };
  all();
  const std::int64_t after_first = cuda_->device_allocations();
  EXPECT_GT(after_first, 0);
  all();
  all();
  EXPECT_EQ(cuda_->device_allocations(), after_first);
  // Smaller sizes fit the buffers already there.
  cuda_->percentile(v.data(), 7, 1001, 50.0, out.data());
  cuda_->marching_cubes({random_grid(7, 7, 7, rng, true).view()}, 0.0f);
  EXPECT_EQ(cuda_->device_allocations(), after_first);
}

// ---- device-pointer entry points --------------------------------------------------------------

#if ARAPD_WITH_CUDA

// A device copy of a host vector, freed at scope exit.
template <typename T>
class DeviceVector {
 public:
  explicit DeviceVector(std::size_t n) : n_(n) {
    if (cudaMalloc(&ptr_, std::max<std::size_t>(n, 1) * sizeof(T)) != cudaSuccess) {
      throw std::runtime_error("test: cudaMalloc failed");
    }
  }
  explicit DeviceVector(const std::vector<T>& host) : DeviceVector(host.size()) {
    if (cudaMemcpy(ptr_, host.data(), host.size() * sizeof(T), cudaMemcpyHostToDevice) !=
        cudaSuccess) {
      throw std::runtime_error("test: cudaMemcpy failed");
    }
  }
  ~DeviceVector() { cudaFree(ptr_); }
  DeviceVector(const DeviceVector&) = delete;
  DeviceVector& operator=(const DeviceVector&) = delete;
  T* get() const { return static_cast<T*>(ptr_); }
  std::vector<T> host() const {
    std::vector<T> out(n_);
    if (cudaMemcpy(out.data(), ptr_, n_ * sizeof(T), cudaMemcpyDeviceToHost) != cudaSuccess) {
      throw std::runtime_error("test: cudaMemcpy failed");
    }
    return out;
  }

 private:
  void* ptr_ = nullptr;
  std::size_t n_ = 0;
};

class CudaDevice : public CudaFixture {
 protected:
  CudaBackend& dev() { return static_cast<CudaBackend&>(*cuda_); }
};

TEST_F(CudaDevice, PercentileDeviceEqualsHostPath) {
  const std::int64_t rows = 1003, cols = 129;
  const std::vector<float> v = awkward_rows(rows, cols, 41);
  std::vector<float> want(rows);
  cpu_.percentile(v.data(), rows, cols, 80.0, want.data());
  DeviceVector<float> d_v(v), d_out(static_cast<std::size_t>(rows));
  dev().percentile_device(d_v.get(), rows, cols, 80.0, d_out.get());
  const std::vector<float> got = d_out.host();
  for (std::int64_t r = 0; r < rows; ++r) ASSERT_EQ(bits(got[r]), bits(want[r])) << "row " << r;
  EXPECT_THROW(dev().percentile_device(d_v.get(), rows, cols, 101.0, d_out.get()),
               geometry::InputError);
}

TEST_F(CudaDevice, FitRotationsDeviceEqualsHostPathAndCachesTheAdjacency) {
  std::mt19937_64 rng(42);
  const geometry::TriMesh m = geometry::icosphere(7);  // 492 vertices
  const Index n = static_cast<Index>(m.V.rows());
  const Adjacency adj = geometry::adjacency(m.F, n);
  Stack P, Q;
  for (int s = 0; s < 5; ++s) P.push(geometry::smooth_deform(m.V, rng));
  for (int t = 0; t < 3; ++t) Q.push(geometry::smooth_deform(m.V, rng));
  const std::vector<Index> pairs = {2, 0, 1, 1, 2};
  const std::size_t items = static_cast<std::size_t>(5 * n);
  std::vector<float> want_maps(9 * items), want_res(items);
  cuda_->fit_rotations(P.view(), Q.view(), pairs, adj, {}, want_maps.data(), want_res.data());

  DeviceVector<float> d_P(P.data), d_Q(Q.data), d_maps(9 * items), d_res(items);
  DeviceVector<std::int32_t> d_pairs(std::vector<std::int32_t>(pairs.begin(), pairs.end()));
  dev().fit_rotations_device(d_P.get(), 5, d_Q.get(), 3, n, d_pairs.get(), adj, {}, d_maps.get(),
                             d_res.get());
  const std::int64_t allocations = cuda_->device_allocations();
  dev().fit_rotations_device(d_P.get(), 5, d_Q.get(), 3, n, d_pairs.get(), adj, {}, d_maps.get(),
                             d_res.get());
  EXPECT_EQ(cuda_->device_allocations(), allocations);
  EXPECT_EQ(d_maps.host(), want_maps);
  EXPECT_EQ(d_res.host(), want_res);

  // A pair index outside the Q set: NaN for that pair, the others unchanged.
  DeviceVector<std::int32_t> d_bad(std::vector<std::int32_t>{2, 0, 7, 1, 2});
  dev().fit_rotations_device(d_P.get(), 5, d_Q.get(), 3, n, d_bad.get(), adj, {}, nullptr,
                             d_res.get());
  const std::vector<float> res = d_res.host();
  for (std::size_t k = 0; k < items; ++k) {
    if (k / n == 2) {
      ASSERT_TRUE(std::isnan(res[k])) << k;
    } else {
      ASSERT_EQ(res[k], want_res[k]) << k;
    }
  }
}

TEST_F(CudaDevice, BareRotationFitsMatchCpu) {
  std::mt19937_64 rng(43);
  std::normal_distribution<float> g;
  const std::int64_t count = 1001;
  std::vector<float> M(9 * count), want(9 * count);
  for (float& x : M) x = g(rng);
  geometry::fit_rotations(count, M.data(), want.data());
  DeviceVector<float> d_M(M), d_R(9 * count);
  dev().fit_rotations_bare_device(d_M.get(), count, d_R.get());
  const std::vector<float> got = d_R.host();
  int bad = 0;
  for (std::int64_t m = 0; m < count; ++m) {
    // Random Gaussian M can have nearly equal singular values, where R is ill-conditioned: compare
    // the objective trace(R M) instead of the entries, and check R is a rotation.
    Eigen::Map<const Eigen::Matrix<float, 3, 3, Eigen::RowMajor>> Mm(M.data() + 9 * m),
        Rg(got.data() + 9 * m), Rw(want.data() + 9 * m);
    const double tg = (Rg * Mm).trace(), tw = (Rw * Mm).trace();
    const bool ok = std::abs(tg - tw) <= 1e-4 * (1 + std::abs(tw)) &&
                    std::abs(Rg.cast<double>().determinant() - 1) < 1e-4;
    if (!ok && ++bad <= 3) ADD_FAILURE() << "matrix " << m << ": trace " << tg << " vs " << tw;
  }
  EXPECT_EQ(bad, 0);
}

TEST_F(CudaDevice, ChamferCostMatrixDeviceEqualsHostPath) {
  std::mt19937_64 rng(44);
  const std::vector<float> A = random_stack(7, 1000, rng), B = random_stack(3, 7, rng);
  const ShapeStackView a{A.data(), 7, 1000}, b{B.data(), 3, 7};
  DeviceVector<float> d_A(A), d_B(B);
  DeviceVector<double> d_out(21);
  for (geometry::ChamferMeasure m :
       {geometry::ChamferMeasure::kChamfer, geometry::ChamferMeasure::kChamferSquared,
        geometry::ChamferMeasure::kHausdorff}) {
    const geometry::RowMatrixXd want = cuda_->chamfer_hausdorff(a, b, m);
    dev().chamfer_cost_matrix_device(d_A.get(), 7, 1000, d_B.get(), 3, 7, m, d_out.get());
    const std::vector<double> got = d_out.host();
    for (int k = 0; k < 21; ++k) EXPECT_EQ(got[k], want(k / 3, k % 3)) << k;
  }
}

#endif  // ARAPD_WITH_CUDA

}  // namespace
}  // namespace arapd::gpu
