#include "geometry/mesh/euler_characteristic.h"

#include <string>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/mesh/edges.h"

namespace arapd::geometry {
namespace {

void check_indices(const MatrixX3i& F, Index num_vertices) {
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (F(f, c) < 0 || F(f, c) >= num_vertices) {
        throw InputError("euler_characteristic: F(" + std::to_string(f) + ", " + std::to_string(c) +
                         ") = " + std::to_string(F(f, c)) + " is outside [0, " +
                         std::to_string(num_vertices) + ")");
      }
    }
  }
}

}  // namespace

Index euler_characteristic(const MatrixX3i& F) {
  const Index n = F.size() > 0 ? F.maxCoeff() + 1 : 0;
  check_indices(F, n);
  std::vector<bool> used(n, false);
  Index num_used = 0;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (!used[F(f, c)]) {
        used[F(f, c)] = true;
        ++num_used;
      }
    }
  }
  return num_used - static_cast<Index>(edges(F).rows()) + static_cast<Index>(F.rows());
}

Index euler_characteristic(const MatrixX3i& F, Index num_vertices) {
  check_indices(F, num_vertices);
  return num_vertices - static_cast<Index>(edges(F).rows()) + static_cast<Index>(F.rows());
}

}  // namespace arapd::geometry
