#pragma once
// The argument checks that every device backend (vulkan, cuda) shares with geometry/: the same
// error kind (geometry::InputError) and messages, so each backend rejects the same inputs the
// same way as the cpu backend. Internal to gpu/ (the backends' .cpp files include it).

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/core/scalar_grid.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::gpu {

// percentile: p in [0, 100] (not NaN), and at least one value per row when there are rows.
void check_percentile_args(std::int64_t rows, std::int64_t cols, double p);

// fit_rotations: `what` ("P" or "Q") has n points per shape; the adjacency must have n vertices.
void check_fit_sizes(const char* what, std::int64_t n, const geometry::Adjacency& adjacency);
// fit_rotations: affine_rcond in [0, 1).
void check_fit_options(const geometry::FitRotationsOptions& options);
// All of fit_rotations' checks: P and Q have the adjacency's vertex count per shape, one pair index
// into Q per P shape, affine_rcond in [0, 1). (options.simd concerns the CPU path only.)
void check_fit_args(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                    const std::vector<geometry::Index>& pairs, const geometry::Adjacency& adjacency,
                    const geometry::FitRotationsOptions& options);

// A shape stack with non-negative dimensions.
void check_stack(const geometry::ShapeStackView& s, const std::string& what);
// Shape k of a stack: at least one point, data present, every coordinate finite.
void check_shape(const geometry::ShapeStackView& s, std::int64_t k, const std::string& what);

// chamfer_hausdorff's checks in the order of geometry::chamfer_hausdorff: every reference shape
// (B), then the pair indices, then the query shapes (A) that some pair uses.
void check_chamfer_pairs(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
                         const std::vector<geometry::ShapePair>& pairs);
// The same for the all-pairs matrix: every shape of B, then every shape of A.
void check_chamfer_all(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B);
// Whether A and B are the very same collection (same memory, shapes and points): the all-pairs
// matrix is then symmetric with a zero diagonal, as geometry::ChamferHausdorffSolver's
// solve(measure) computes it.
bool same_collection(const geometry::ShapeStackView& A, const geometry::ShapeStackView& B);
// The pairs the all-pairs matrix needs: every (a, b) of A x B, row-major; for the same
// collection only the pairs a < b (half the work; the rest follows by symmetry).
std::vector<geometry::ShapePair> all_pairs(const geometry::ShapeStackView& A,
                                           const geometry::ShapeStackView& B);

// marching_cubes: extents >= 0, values present, a finite box with spacing > 0, a finite iso.
void check_mc_grid(const geometry::ScalarGridView& g, float iso);

}  // namespace arapd::gpu
