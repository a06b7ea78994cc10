#pragma once
// Farthest-point sampling (FPS): a well-spread subset of a point set, as used by the PointNet++
// encoder's set abstraction (DESIGN.md section 3, learn/) and to pick landmark points.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct FarthestPointSamplingOptions {
  // First index; -1 draws it uniformly from [0, #P) with a std::mt19937_64 seeded by `seed`.
  Index start = -1;
  // Seed for the start index when start = -1.
  std::uint64_t seed = 0;
};

// Indices of k points of P (#P by 3, any units): the first is the start, and each next one is the
// point farthest (Euclidean) from those already chosen, ties going to the lowest index. O(k #P)
// time, O(#P) memory. The indices are distinct, even when P has repeated points (once every
// location is taken, the remaining duplicates come in index order). The result depends only on P,
// k and the options (not on the thread count). Throws InputError when k < 0, k > #P, start is out
// of range, or P has a non-finite coordinate.
std::vector<Index> farthest_point_sampling(const Eigen::Ref<const MatrixX3d>& P, Index k,
                                           const FarthestPointSamplingOptions& options = {});
// The same for float32 points (distances still in double).
std::vector<Index> farthest_point_sampling(const Eigen::Ref<const MatrixX3f>& P, Index k,
                                           const FarthestPointSamplingOptions& options = {});

}  // namespace arapd::geometry
