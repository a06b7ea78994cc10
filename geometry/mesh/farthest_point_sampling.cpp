#include "geometry/mesh/farthest_point_sampling.h"

#include <limits>
#include <random>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

template <class Matrix>
std::vector<Index> fps(const Matrix& P, Index k, const FarthestPointSamplingOptions& options) {
  const Eigen::Index n = P.rows();
  if (k < 0 || k > n) {
    throw InputError("farthest_point_sampling: k = " + std::to_string(k) + " with " +
                     std::to_string(n) + " points (expected 0 <= k <= #P)");
  }
  if (!P.allFinite()) throw InputError("farthest_point_sampling: non-finite coordinate in P");
  std::vector<Index> out;
  if (k == 0) return out;
  Index start = options.start;
  if (start == -1) {
    std::mt19937_64 rng(options.seed);
    start = Index(std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng));
  } else if (start < 0 || start >= n) {
    throw InputError("farthest_point_sampling: start = " + std::to_string(start) +
                     " is outside [0, " + std::to_string(n) + ")");
  }
  out.reserve(std::size_t(k));
  // d[i] = squared distance from point i to the chosen set; chosen points are marked with -1 so
  // they are never chosen again, even among coincident points at distance 0.
  std::vector<double> d(std::size_t(n), std::numeric_limits<double>::infinity());
  Eigen::Index next = start;
  // Parallel only when a pass is long enough to amortise the fork (about 50k points).
  const bool parallel = n >= 50000;
  for (Index s = 0; s < k; ++s) {
    out.push_back(Index(next));
    d[std::size_t(next)] = -1;
    if (s + 1 == k) break;
    const double cx = double(P(next, 0)), cy = double(P(next, 1)), cz = double(P(next, 2));
    double best = -2;
    Eigen::Index arg = 0;
#pragma omp parallel if (parallel)
    {
      double t_best = -2;
      Eigen::Index t_arg = 0;
#pragma omp for schedule(static) nowait
      for (Eigen::Index i = 0; i < n; ++i) {
        double& di = d[std::size_t(i)];
        if (di >= 0) {
          const double dx = double(P(i, 0)) - cx, dy = double(P(i, 1)) - cy,
                       dz = double(P(i, 2)) - cz;
          const double e = dx * dx + dy * dy + dz * dz;
          if (e < di) di = e;
        }
        if (di > t_best) {  // strict: the lowest index wins a tie within a thread's range
          t_best = di;
          t_arg = i;
        }
      }
#pragma omp critical
      if (t_best > best || (t_best == best && t_arg < arg)) {
        best = t_best;
        arg = t_arg;
      }
    }
    next = arg;
  }
  return out;
}

}  // namespace

std::vector<Index> farthest_point_sampling(const Eigen::Ref<const MatrixX3d>& P, Index k,
                                           const FarthestPointSamplingOptions& options) {
  return fps(P, k, options);
}

std::vector<Index> farthest_point_sampling(const Eigen::Ref<const MatrixX3f>& P, Index k,
                                           const FarthestPointSamplingOptions& options) {
  return fps(P, k, options);
}

}  // namespace arapd::geometry
