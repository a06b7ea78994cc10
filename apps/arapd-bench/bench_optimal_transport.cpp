// Benchmarks of optimal_transport (family "optimal_transport"): exact OT between uniform
// distributions on two smoothly deformed sphere point sets with squared-Euclidean costs, as in
// /work/shared/bench/peers.py case e (POT ot.emd 0.5-0.7 s at 2000 x 2000). The error column is
// |cost - reference|, the reference being one network simplex solve on the complete n^2-arc graph
// (no column generation), the method of POT's ot.emd.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench.h"
#include "geometry/core/random_shapes.h"
#include "geometry/kernels/optimal_transport.h"

namespace arapd::bench {
namespace {

using geometry::MatrixX3d;

// Points on a sphere, smoothly deformed: peers.py case e.
MatrixX3d deformed_sphere(Eigen::Index n, std::mt19937_64& rng) {
  return geometry::smooth_deform(geometry::sphere_points(n, rng), rng, 0.15, 5, false);
}

void bench_optimal_transport(Bench& bench) {
  const std::vector<Eigen::Index> sizes = bench.quick()
                                              ? std::vector<Eigen::Index>{200, 500}
                                              : std::vector<Eigen::Index>{500, 1000, 2000};
  for (Eigen::Index n : sizes) {
    std::mt19937_64 rng(20 + n);
    const MatrixX3d x = deformed_sphere(n, rng);
    MatrixX3d y = deformed_sphere(n, rng);
    y.col(0).array() += 0.2;
    geometry::RowMatrixXd C(n, n);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) C(i, j) = (x.row(i) - y.row(j)).squaredNorm();
    }
    geometry::OptimalTransport ot;
    const double t = bench.time([&] { ot = geometry::optimal_transport(C); }, 5);
    geometry::OptimalTransportOptions ref_options;
    ref_options.candidates = 0;
    ref_options.want_plan = false;
    ref_options.solver = geometry::OtSolver::kNetworkSimplex;
    geometry::OptimalTransport dense;
    const double t_dense =
        bench.time([&] { dense = geometry::optimal_transport(C, ref_options); }, 1);
    const double ref = dense.cost;
    const std::string size = std::to_string(n) + "x" + std::to_string(n) + " cost=sqeuclid";
    const std::string peer = n == 2000 ? "; peer POT ot.emd 0.5-0.7 s" : "";
    bench.add("exact_ot", size, t, double(n) * double(n), "cost-entries/s", std::abs(ot.cost - ref),
              "column generation (shortest augmenting paths), " + std::to_string(ot.rounds) +
                  " solves, " + std::to_string(ot.arcs) + " arcs; cost=" + std::to_string(ot.cost) +
                  "; err vs complete graph" + peer);
    bench.add("exact_ot", size + " complete", t_dense, double(n) * double(n), "cost-entries/s", 0.0,
              "LEMON's network simplex on all n^2 arcs, the reference" + peer);
  }
}

}  // namespace

ARAPD_REGISTER_BENCH("optimal_transport", bench_optimal_transport);

}  // namespace arapd::bench
