// Benchmarks of fit_rotations (family "rotations"), on the inputs of /work/shared/bench/peers.py
// case a: (a) bare 3x3 rotation fits of noisy rotations times anisotropic scales; (b) per-vertex
// fits (M build + SVD + R + residual) on icospheres under smooth deformations, many pairs against
// a shared target set. Errors are against the double reference fit_rotations_reference
// (Eigen::JacobiSVD), on a subsample where noted.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench.h"
#include "geometry/core/random_shapes.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/backend.h"

namespace arapd::bench {
namespace {

using geometry::FitMode;
using geometry::Index;
using geometry::MatrixX3d;
using geometry::random_rotation;
using geometry::smooth_deform;

void append(std::vector<float>& out, const MatrixX3d& X) {
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    for (int c = 0; c < 3; ++c) out.push_back(static_cast<float>(X(i, c)));
  }
}

MatrixX3d shape_of(const std::vector<float>& data, std::int64_t s, std::int64_t n) {
  MatrixX3d X(n, 3);
  for (std::int64_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) X(i, c) = data[(s * n + i) * 3 + c];
  }
  return X;
}

void bench_bare(Bench& bench) {
  const std::vector<std::int64_t> sizes = bench.quick()
                                              ? std::vector<std::int64_t>{10'000}
                                              : std::vector<std::int64_t>{100'000, 1'000'000};
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.2, 2.0);
  std::vector<Eigen::Matrix3d> rotations(1000);
  for (auto& R : rotations) R = random_rotation(rng);
  for (std::int64_t B : sizes) {
    std::vector<float> M(9 * B), R(9 * B);
    std::uniform_int_distribution<int> pick(0, 999);
    for (std::int64_t m = 0; m < B; ++m) {
      Eigen::Matrix3d A =
          rotations[pick(rng)] * Eigen::Vector3d(u(rng), u(rng), u(rng)).asDiagonal();
      for (int k = 0; k < 9; ++k)
        M[9 * m + k] = static_cast<float>(A(k / 3, k % 3) + 0.05 * g(rng));
    }
    const double t = bench.time([&] { geometry::fit_rotations(B, M.data(), R.data()); });
    const std::int64_t checked = std::min<std::int64_t>(B, 20'000);
    std::vector<Eigen::Matrix3d> Md(checked);
    for (std::int64_t m = 0; m < checked; ++m) {
      for (int k = 0; k < 9; ++k) Md[m](k / 3, k % 3) = M[9 * m + k];
    }
    const std::vector<Eigen::Matrix3d> ref = geometry::fit_rotations_reference(Md);
    double err = 0;
    for (std::int64_t m = 0; m < checked; ++m) {
      for (int k = 0; k < 9; ++k)
        err = std::max(err, std::abs(R[9 * m + k] - ref[m](k / 3, k % 3)));
    }
    bench.add("rotation_fit_3x3", "B=" + std::to_string(B), t, static_cast<double>(B), "fits/s",
              err, "R entries vs JacobiSVD f64 on " + std::to_string(checked) + " fits");
  }
}

void bench_per_vertex(Bench& bench) {
  struct Size {
    int freq;
    std::vector<int> pairs;
  };
  const bool cpu = bench.backend_name() == "cpu";
  // cuda also runs issue 7's target size, 4000 pairs of ~7k vertices (28M fits; the time
  // includes the host-device transfers of the Backend interface).
  const std::vector<Size> sizes = bench.quick() ? std::vector<Size>{{10, {1, 10}}, {26, {1, 10}}}
                                  : cpu         ? std::vector<Size>{{10, {1, 10, 100, 1000}},
                                                                    {16, {1, 10, 100, 1000}},
                                                                    {26, {1, 10, 100, 1000}}}
                                  : bench.backend_name() == "cuda"
                                      ? std::vector<Size>{{26, {1, 100, 4000}}}
                                      : std::vector<Size>{{26, {1, 100}}};
  for (const Size& size : sizes) {
    const geometry::TriMesh mesh = geometry::icosphere(size.freq);
    const std::int64_t n = mesh.V.rows();
    const geometry::Adjacency adj = geometry::adjacency(mesh.F, static_cast<Index>(n));
    std::mt19937_64 rng(2);
    // Targets: a shared set of T = 16 shapes; sources: 100 distinct deformations, cycled.
    const int T = 16, distinct = 100;
    std::vector<float> qdata, pdistinct;
    for (int t = 0; t < T; ++t) append(qdata, smooth_deform(mesh.V, rng));
    for (int s = 0; s < distinct; ++s) append(pdistinct, smooth_deform(mesh.V, rng));
    for (int B : size.pairs) {
      std::vector<float> pdata(static_cast<std::size_t>(3) * n * B);
      for (int b = 0; b < B; ++b) {
        std::copy_n(pdistinct.begin() + 3 * n * (b % distinct), 3 * n, pdata.begin() + 3 * n * b);
      }
      std::vector<Index> pairs(B);
      for (int b = 0; b < B; ++b) pairs[b] = (b * 7) % T;
      std::vector<float> r(static_cast<std::size_t>(n) * B);
      const geometry::ShapeStackView P{pdata.data(), B, n}, Q{qdata.data(), T, n};
      const double t = bench.time(
          [&] { bench.backend().fit_rotations(P, Q, pairs, adj, {}, nullptr, r.data()); });
      const int checked = std::min(B, 2);
      double err = 0;
      for (int b = 0; b < checked; ++b) {
        Eigen::VectorXd ref;
        geometry::fit_rotations_reference(shape_of(pdata, b, n), shape_of(qdata, pairs[b], n), adj,
                                          {}, nullptr, &ref);
        for (std::int64_t i = 0; i < n; ++i) err = std::max(err, std::abs(r[b * n + i] - ref(i)));
      }
      const std::string label = std::to_string(n) + "v x " + std::to_string(B) + " pairs";
      bench.add("rotation_fit_mesh", label, t, static_cast<double>(B), "pairs/s", err,
                "rigid, residuals only; r_i vs f64 on " + std::to_string(checked) + " pairs; " +
                    std::to_string(static_cast<long long>(n) * B) + " vertex fits");
      if (B == 100 && size.freq == 26) {
        std::vector<float> maps(static_cast<std::size_t>(9) * n * B);
        for (FitMode mode : {FitMode::kRigid, FitMode::kSimilarity, FitMode::kAffine}) {
          geometry::FitRotationsOptions opt;
          opt.mode = mode;
          const double tm = bench.time(
              [&] { bench.backend().fit_rotations(P, Q, pairs, adj, opt, maps.data(), r.data()); });
          Eigen::VectorXd ref;
          geometry::fit_rotations_reference(shape_of(pdata, 0, n), shape_of(qdata, pairs[0], n),
                                            adj, opt, nullptr, &ref);
          double e = 0;
          for (std::int64_t i = 0; i < n; ++i) e = std::max(e, std::abs(r[i] - ref(i)));
          const char* name = mode == FitMode::kRigid        ? "rigid"
                             : mode == FitMode::kSimilarity ? "similarity"
                                                            : "affine";
          bench.add("rotation_fit_mesh", label + " " + name + "+maps", tm, static_cast<double>(B),
                    "pairs/s", e, "maps and residuals written; r_i vs f64 on 1 pair");
        }
      }
    }
  }
}

// The bare 3x3 fits time geometry/'s SoA kernel directly (no backend has that entry point); the
// per-vertex fits go through the chosen gpu::Backend.
void bench_rotations(Bench& bench) {
  if (bench.backend_name() == "cpu") {
    bench_bare(bench);
  } else {
    std::printf("# rotation_fit_3x3: geometry/ kernel only; skipped for the %s backend\n",
                bench.backend_name().c_str());
  }
  bench_per_vertex(bench);
}

}  // namespace

ARAPD_REGISTER_BENCH("rotations", bench_rotations);

}  // namespace arapd::bench
