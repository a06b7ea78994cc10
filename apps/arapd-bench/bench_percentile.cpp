// Benchmark of percentile (family "percentile", through the chosen gpu::Backend): the 80th
// percentile of every row of a
// (2000, 6890) float32 array (peers.py case b; 6890 = SMPL vertex count), residual-like positive
// values. Error: against sorting, on a subsample of rows (exact selection, so 0 expected).
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "bench.h"
#include "geometry/kernels/percentile_rank.h"
#include "gpu/backend.h"

namespace arapd::bench {
namespace {

void bench_percentile(Bench& bench) {
  const std::int64_t rows = bench.quick() ? 200 : 2000, cols = 6890;
  std::mt19937 rng(3);
  std::lognormal_distribution<float> dist(-5.f, 1.f);
  std::vector<float> values(rows * cols);
  for (auto& x : values) x = dist(rng);
  std::vector<float> out(rows);
  for (double p : {80.0, 50.0}) {
    const double t =
        bench.time([&] { bench.backend().percentile(values.data(), rows, cols, p, out.data()); });
    double err = 0;
    const std::int64_t k = geometry::percentile_rank(p, cols);
    for (std::int64_t r = 0; r < rows; r += 37) {
      std::vector<float> row(values.begin() + r * cols, values.begin() + (r + 1) * cols);
      std::sort(row.begin(), row.end());
      err = std::max(err, static_cast<double>(std::abs(out[r] - row[k - 1])));
    }
    bench.add("percentile",
              std::to_string(rows) + "x" + std::to_string(cols) + " p" +
                  std::to_string(static_cast<int>(p)),
              t, static_cast<double>(rows * cols), "values/s", err,
              "nearest rank; vs std::sort on every 37th row");
  }
}

}  // namespace

ARAPD_REGISTER_BENCH("percentile", bench_percentile);

}  // namespace arapd::bench
