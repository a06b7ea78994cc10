// Benchmarks of chamfer_hausdorff (family "distances"): one pair at 2048 and 6890 points, and
// the all-pairs Chamfer cost matrix of 100 shapes (the d_W ground metric), on the inputs of
// /work/shared/bench/peers.py case d (smoothly deformed sphere points). Errors are against the
// brute-force double reference chamfer_hausdorff_reference.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench.h"
#include "geometry/chamfer_hausdorff.h"

namespace arapd::bench {
namespace {

using geometry::MatrixX3d;
using geometry::MatrixX3f;

MatrixX3d sphere_points(Eigen::Index n, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  MatrixX3d p(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    p.row(i) = Eigen::RowVector3d(g(rng), g(rng), g(rng)).normalized();
  }
  return p;
}

// q = p + sum_k (amp / waves) sin(w_k . p + phi_k) d_k: peers.py smooth_deform without rotation.
MatrixX3d smooth_deform(const MatrixX3d& p, std::mt19937_64& rng, double amp, int waves = 5) {
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.0, 2.0 * M_PI);
  MatrixX3d q = p;
  for (int k = 0; k < waves; ++k) {
    const Eigen::RowVector3d w(1.5 * g(rng), 1.5 * g(rng), 1.5 * g(rng));
    const Eigen::RowVector3d d = Eigen::RowVector3d(g(rng), g(rng), g(rng)).normalized();
    const double phase = u(rng);
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      q.row(i) += (amp / waves) * std::sin(p.row(i).dot(w) + phase) * d;
    }
  }
  return q;
}

double max_abs_err(const geometry::ChamferHausdorff& r, const geometry::ChamferHausdorff& e) {
  return std::max({std::abs(r.chamfer - e.chamfer), std::abs(r.chamfer_squared - e.chamfer_squared),
                   std::abs(r.hausdorff - e.hausdorff)});
}

void bench_distances(Bench& bench) {
  // (a) one pair, trees built inside the timed call (as peers' cKDTree build+query).
  const std::vector<Eigen::Index> sizes =
      bench.quick() ? std::vector<Eigen::Index>{512, 2048} : std::vector<Eigen::Index>{2048, 6890};
  for (Eigen::Index n : sizes) {
    std::mt19937_64 rng(10 + n);
    const MatrixX3f A = smooth_deform(sphere_points(n, rng), rng, 0.15).cast<float>();
    const MatrixX3f B = smooth_deform(sphere_points(n, rng), rng, 0.15).cast<float>();
    geometry::ChamferHausdorff r;
    const double t = bench.time([&] { r = geometry::chamfer_hausdorff(A, B); }, 21);
    const auto e =
        geometry::chamfer_hausdorff_reference(A.cast<double>().eval(), B.cast<double>().eval());
    const std::string peer = n == 2048   ? "cKDTree build+query 2.7-3.7 ms"
                             : n == 6890 ? "cKDTree build+query 10.5-12.5 ms"
                                         : "";
    bench.add("chamfer+hausdorff", "N=" + std::to_string(n), t, double(n) * double(n), "pairs/s",
              max_abs_err(r, e), "err: max over chamfer, chamfer_sq, hausdorff; peer " + peer);
  }

  // (b) all-pairs squared-Chamfer cost matrix, S x S shapes of 2048 points, trees built inside.
  const int S = bench.quick() ? 20 : 100;
  const Eigen::Index n = 2048;
  std::mt19937_64 rng(77);
  std::vector<float> stack(std::size_t(3 * n * S));
  std::vector<MatrixX3f> shapes;
  for (int s = 0; s < S; ++s) {
    shapes.push_back(smooth_deform(sphere_points(n, rng), rng, 0.3).cast<float>());
    std::copy_n(shapes.back().data(), 3 * n, stack.data() + 3 * n * s);
  }
  const geometry::ShapeStackView view{stack.data(), S, n};
  geometry::RowMatrixXd C;
  const double t = bench.time(
      [&] {
        C = geometry::chamfer_hausdorff(view, view, geometry::ChamferMeasure::kChamferSquared);
      },
      5);
  // Check a spread of entries against the brute-force reference (all S^2 would take minutes).
  double err = 0;
  for (int k = 0; k < 8; ++k) {
    const int a = (k * 37) % S, b = (k * 53 + 11) % S;
    const auto e = geometry::chamfer_hausdorff_reference(shapes[a].cast<double>().eval(),
                                                         shapes[b].cast<double>().eval());
    err = std::max(err, std::abs(C(a, b) - e.chamfer_squared));
  }
  const std::string size = std::to_string(S) + "x" + std::to_string(S) + " N=" + std::to_string(n);
  bench.add("chamfer_costmatrix", size, t, double(S) * S, "shape-pairs/s", err,
            "chamfer_sq, trees built in call; err on 8 entries; peer cKDTree 6-7 s at 100x100");
  // Same with the reference collection's trees precomputed (d_W against a fixed training set).
  geometry::ChamferHausdorffSolver solver;
  solver.precompute(view);
  const double t2 =
      bench.time([&] { C = solver.solve(view, geometry::ChamferMeasure::kChamferSquared); }, 5);
  bench.add("chamfer_costmatrix", size + " precomp", t2, double(S) * S, "shape-pairs/s", 0.0,
            "reference trees prebuilt (solver.precompute)");
}

}  // namespace

ARAPD_REGISTER_BENCH("distances", bench_distances);

}  // namespace arapd::bench
