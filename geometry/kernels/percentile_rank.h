#pragma once
// The nearest rank of a percentile (geometry/kernels/percentile.h), the one rule every backend
// (cpu, vulkan, cuda) selects by.

#include <cstdint>

namespace arapd::geometry {

// The 1-based rank k of the p-th percentile of n values under the nearest-rank definition:
// k = max(1, ceil(p n / 100)), at most n. p n / 100 within 1e-9 relative (1e-9 absolute below 1)
// of an integer counts as that integer, so float noise in the product does not push a whole rank
// up by one: p = 100 * 641 / 1001 gives k = 641 although p n / 100 is 641.0000000000001 in
// double.
// p: percent in [0, 100]; n >= 1 (the callers check both).
std::int64_t percentile_rank(double p, std::int64_t n);

}  // namespace arapd::geometry
