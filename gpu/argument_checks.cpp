#include "gpu/argument_checks.h"

#include <cmath>
#include <sstream>

#include "geometry/core/error.h"

namespace arapd::gpu {

void check_percentile_args(std::int64_t rows, std::int64_t cols, double p) {
  if (!(p >= 0.0 && p <= 100.0)) {
    throw geometry::InputError("percentile: p = " + std::to_string(p) + ", expected [0, 100]");
  }
  if (rows > 0 && cols < 1) {
    throw geometry::InputError("percentile: rows have " + std::to_string(cols) +
                               " values, expected at least 1");
  }
}

void check_fit_sizes(const char* what, std::int64_t n, const geometry::Adjacency& adjacency) {
  if (n != adjacency.num_vertices()) {
    throw geometry::InputError(std::string("fit_rotations: ") + what + " has " + std::to_string(n) +
                               " points per shape, the adjacency has " +
                               std::to_string(adjacency.num_vertices()) + " vertices");
  }
}

void check_fit_options(const geometry::FitRotationsOptions& options) {
  if (!(options.affine_rcond >= 0 && options.affine_rcond < 1)) {
    throw geometry::InputError("fit_rotations: affine_rcond must be in [0, 1)");
  }
}

void check_fit_args(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                    const std::vector<geometry::Index>& pairs, const geometry::Adjacency& adjacency,
                    const geometry::FitRotationsOptions& options) {
  check_fit_sizes("P", P.num_points, adjacency);
  check_fit_sizes("Q", Q.num_points, adjacency);
  if (static_cast<std::int64_t>(pairs.size()) != P.num_shapes) {
    throw geometry::InputError("fit_rotations: pairs has " + std::to_string(pairs.size()) +
                               " entries, expected one per P shape (" +
                               std::to_string(P.num_shapes) + ")");
  }
  for (std::size_t b = 0; b < pairs.size(); ++b) {
    if (pairs[b] < 0 || pairs[b] >= Q.num_shapes) {
      throw geometry::InputError("fit_rotations: pairs[" + std::to_string(b) +
                                 "] = " + std::to_string(pairs[b]) + ", expected [0, " +
                                 std::to_string(Q.num_shapes) + ")");
    }
  }
  check_fit_options(options);
}

void check_stack(const geometry::ShapeStackView& s, const std::string& what) {
  if (s.num_shapes < 0 || s.num_points < 0) {
    throw geometry::InputError(what + ": negative shape stack dimensions");
  }
}

void check_shape(const geometry::ShapeStackView& s, std::int64_t k, const std::string& what) {
  if (s.num_points == 0) {
    throw geometry::InputError(what + ": empty point set (expected at least one point)");
  }
  if (s.data == nullptr) throw geometry::InputError(what + ": null data pointer");
  const float* p = s.shape(k);
  for (std::int64_t i = 0; i < 3 * s.num_points; ++i) {
    if (!std::isfinite(p[i])) {
      throw geometry::InputError(what + ": non-finite coordinate at point " +
                                 std::to_string(i / 3));
    }
  }
}

void check_chamfer_pairs(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
                         const std::vector<geometry::ShapePair>& pairs) {
  check_stack(B, "reference collection");
  for (std::int64_t k = 0; k < B.num_shapes; ++k) check_shape(B, k, "reference collection");
  check_stack(A, "query collection");
  std::vector<char> needed(static_cast<std::size_t>(A.num_shapes), 0);
  for (const geometry::ShapePair& p : pairs) {
    if (p.a < 0 || p.a >= A.num_shapes || p.b < 0 || p.b >= B.num_shapes) {
      throw geometry::InputError("shape pair (" + std::to_string(p.a) + ", " + std::to_string(p.b) +
                                 ") out of range: query collection has " +
                                 std::to_string(A.num_shapes) + " shapes, reference collection " +
                                 std::to_string(B.num_shapes));
    }
    needed[static_cast<std::size_t>(p.a)] = 1;
  }
  for (std::int64_t k = 0; k < A.num_shapes; ++k) {
    if (needed[static_cast<std::size_t>(k)]) check_shape(A, k, "query collection");
  }
}

void check_chamfer_all(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B) {
  check_stack(B, "reference collection");
  for (std::int64_t k = 0; k < B.num_shapes; ++k) check_shape(B, k, "reference collection");
  check_stack(A, "query collection");
  for (std::int64_t k = 0; k < A.num_shapes; ++k) check_shape(A, k, "query collection");
}

bool same_collection(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B) {
  return A.data == B.data && A.num_shapes == B.num_shapes && A.num_points == B.num_points;
}

std::vector<geometry::ShapePair> all_pairs(const geometry::ShapeStackView& A,
                                           const geometry::ShapeStackView& B) {
  const bool same = same_collection(A, B);
  std::vector<geometry::ShapePair> pairs;
  pairs.reserve(static_cast<std::size_t>(A.num_shapes * B.num_shapes));
  for (std::int64_t a = 0; a < A.num_shapes; ++a) {
    for (std::int64_t b = same ? a + 1 : 0; b < B.num_shapes; ++b) {
      pairs.push_back({static_cast<geometry::Index>(a), static_cast<geometry::Index>(b)});
    }
  }
  return pairs;
}

void check_mc_grid(const geometry::ScalarGridView& g, float iso) {
  if (g.nx < 0 || g.ny < 0 || g.nz < 0) {
    throw geometry::InputError("marching_cubes: grid size " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                               " has a negative extent; expected nx, ny, nz >= 0");
  }
  if (g.num_values() > 0 && g.values == nullptr) {
    throw geometry::InputError("marching_cubes: grid values are null for a non-empty grid");
  }
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(g.box.origin[a])) {
      throw geometry::InputError(
          "marching_cubes: box origin is not finite; expected finite coordinates");
    }
    if (!(std::isfinite(g.box.spacing[a]) && g.box.spacing[a] > 0)) {
      std::ostringstream s;
      s << "marching_cubes: box spacing along axis " << a << " is " << g.box.spacing[a]
        << "; expected a finite value > 0";
      throw geometry::InputError(s.str());
    }
  }
  if (!std::isfinite(iso)) throw geometry::InputError("marching_cubes: iso value is not finite");
}

}  // namespace arapd::gpu
