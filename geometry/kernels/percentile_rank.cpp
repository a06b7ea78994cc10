#include "geometry/kernels/percentile_rank.h"

#include <algorithm>
#include <cmath>

namespace arapd::geometry {

std::int64_t percentile_rank(double p, std::int64_t n) {
  const double exact = p * static_cast<double>(n) / 100.0;
  const std::int64_t k = static_cast<std::int64_t>(std::ceil(exact - 1e-9 * std::max(1.0, exact)));
  return std::clamp<std::int64_t>(k, 1, n);
}

}  // namespace arapd::geometry
