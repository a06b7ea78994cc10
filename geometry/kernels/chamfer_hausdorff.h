#pragma once
// Chamfer and Hausdorff distances between 3D point sets, with KD-trees (DESIGN.md section 3,
// kernel `chamfer_hausdorff`; section 5, the ground metric of d_W and the Hausdorff of e_t, d_n).
//
// Definitions, for finite non-empty sets A and B in R^3 and the Euclidean norm |.|:
//   d(a, B)          = min_{b in B} |a - b|                  nearest-neighbour (NN) distance
//   mean_a_to_b      = (1/|A|) sum_{a in A} d(a, B)          directed mean NN L2 distance
//   mean_sq_a_to_b   = (1/|A|) sum_{a in A} d(a, B)^2        directed mean squared NN distance
//   hausdorff_a_to_b = max_{a in A} d(a, B)                  directed Hausdorff distance
//   chamfer          = mean_a_to_b + mean_b_to_a             symmetric Chamfer (L2)
//   chamfer_squared  = mean_sq_a_to_b + mean_sq_b_to_a       symmetric squared Chamfer: the
//                      convention of PyTorch3D and of /work/shared/bench/peers.py (case d)
//   hausdorff        = max(hausdorff_a_to_b, hausdorff_b_to_a)  symmetric Hausdorff
// All of them are in the units of the coordinates (squared units for the squared forms), are
// symmetric in (A, B) where the name has no direction, and vanish for A = B.
//
// Precision: inputs are float32 (the layout of vertices.npy). Nearest neighbours are found in
// float32; each NN distance is then re-evaluated in double from the float32 coordinates and
// accumulated in double. The result equals chamfer_hausdorff_reference on the same coordinates
// except where two candidates are tied within float32 rounding, i.e. up to a relative 1e-6 of
// the distance.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

// All distances between one pair (A, B); see the definitions at the top of this file.
struct ChamferHausdorff {
  double mean_a_to_b = 0;       // units
  double mean_b_to_a = 0;       // units
  double mean_sq_a_to_b = 0;    // units^2
  double mean_sq_b_to_a = 0;    // units^2
  double hausdorff_a_to_b = 0;  // units
  double hausdorff_b_to_a = 0;  // units
  double chamfer = 0;           // mean_a_to_b + mean_b_to_a, units
  double chamfer_squared = 0;   // mean_sq_a_to_b + mean_sq_b_to_a, units^2
  double hausdorff = 0;         // max(hausdorff_a_to_b, hausdorff_b_to_a), units
};

// Which measure fills an all-pairs cost matrix.
enum class ChamferMeasure {
  kChamfer,         // ChamferHausdorff::chamfer
  kChamferSquared,  // ChamferHausdorff::chamfer_squared (d_W ground metric as in peers.py)
  kHausdorff,       // ChamferHausdorff::hausdorff (d_n)
};

// Shape a of the query collection against shape b of the reference collection.
struct ShapePair {
  Index a = 0;
  Index b = 0;
};

struct ChamferHausdorffOptions {
  // Largest number of points in a KD-tree leaf. Leaves are scanned 16 queries at a time with
  // vector instructions, so large leaves pay off: 48..96 are within ~10% of each other.
  int leaf_size = 64;
  // OpenMP threads; 0 uses omp_get_max_threads().
  int num_threads = 0;
};

// Sums over the query points of one direction (query set -> target set): what a kernel
// accumulates per direction; every directed and symmetric measure follows from two of them.
struct DirectedDistanceSums {
  double sum = 0;         // sum of nearest-neighbour distances, units
  double sum_sq = 0;      // sum of squared nearest-neighbour distances, units^2
  double max = 0;         // largest nearest-neighbour distance (directed Hausdorff), units
  std::size_t count = 0;  // query points summed

  void merge(const DirectedDistanceSums& o) {
    sum += o.sum;
    sum_sq += o.sum_sq;
    max = o.max > max ? o.max : max;
    count += o.count;
  }
};

// The measures of a pair from the sums of its two directions (a -> b and b -> a; counts > 0).
ChamferHausdorff chamfer_hausdorff_from_sums(const DirectedDistanceSums& a_to_b,
                                             const DirectedDistanceSums& b_to_a);

// The entry of r that `measure` names.
double chamfer_measure(const ChamferHausdorff& r, ChamferMeasure measure);

// Precomputes one KD-tree per shape of a reference collection B (for instance the training
// shapes of d_W and d_n), then answers queries against it many times. Each solve also builds the
// trees of the query shapes it needs (both directions are required) and runs every directed
// (query shape, tree) job as one batch, with OpenMP across jobs.
//
// Algorithm: nanoflann builds each tree (midpoint split, leaves of <= leaf_size points); it is
// flattened with tight per-node boxes and the points are stored in leaf order. A batch walks its
// query points in that order, 16 at a time: the 16 are spatial neighbours, so one depth-first
// traversal serves them all, pruning a subtree whose box is farther from every lane than that
// lane's best distance, and each leaf is scanned as 16-lane vector arithmetic (compiled for
// AVX-512, AVX2 and baseline x86-64, picked at load time). The search is exact.
// A solver is read-only after precompute: solve() may be called concurrently.
class ChamferHausdorffSolver {
 public:
  explicit ChamferHausdorffSolver(const ChamferHausdorffOptions& options = {});
  ~ChamferHausdorffSolver();
  ChamferHausdorffSolver(ChamferHausdorffSolver&&) noexcept;
  ChamferHausdorffSolver& operator=(ChamferHausdorffSolver&&) noexcept;

  // Copies the reference shapes and builds their trees. B: S_b shapes of n points (float32,
  // (S_b, n, 3) row-major), or a vector of #P_s by 3 sets of any sizes, or a single #P by 3 set.
  // Throws InputError on an empty set or a non-finite coordinate.
  void precompute(const ShapeStackView& B);
  void precompute(const std::vector<MatrixX3f>& B);
  void precompute(const Eigen::Ref<const MatrixX3f>& B);

  // Number of reference shapes S_b (0 before precompute).
  Index num_shapes() const;

  // Distances between the query set A (#A by 3) and reference shape b.
  ChamferHausdorff solve(const Eigen::Ref<const MatrixX3f>& A, Index b = 0) const;
  // Distances for each pair (a = index into A, b = index into the reference collection).
  std::vector<ChamferHausdorff> solve(const ShapeStackView& A,
                                      const std::vector<ShapePair>& pairs) const;
  std::vector<ChamferHausdorff> solve(const std::vector<MatrixX3f>& A,
                                      const std::vector<ShapePair>& pairs) const;
  // All pairs: the S_a by S_b matrix whose entry (a, b) is `measure` between A_a and B_b. When A
  // is the very collection given to precompute (same memory), this is solve(measure).
  RowMatrixXd solve(const ShapeStackView& A, ChamferMeasure measure) const;
  RowMatrixXd solve(const std::vector<MatrixX3f>& A, ChamferMeasure measure) const;
  // All pairs within the reference collection: S_b by S_b, symmetric, zero diagonal; half the
  // work of the two-collection form, since every directed pass serves two entries.
  RowMatrixXd solve(ChamferMeasure measure) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One-shot forms of the solver (build the trees of both sides, query, discard).
// One pair: A (#A by 3) and B (#B by 3), float32.
ChamferHausdorff chamfer_hausdorff(const Eigen::Ref<const MatrixX3f>& A,
                                   const Eigen::Ref<const MatrixX3f>& B,
                                   const ChamferHausdorffOptions& options = {});
// A list of pairs between two collections (shape pairs[k].a of A against pairs[k].b of B).
std::vector<ChamferHausdorff> chamfer_hausdorff(const ShapeStackView& A, const ShapeStackView& B,
                                                const std::vector<ShapePair>& pairs,
                                                const ChamferHausdorffOptions& options = {});
std::vector<ChamferHausdorff> chamfer_hausdorff(const std::vector<MatrixX3f>& A,
                                                const std::vector<MatrixX3f>& B,
                                                const std::vector<ShapePair>& pairs,
                                                const ChamferHausdorffOptions& options = {});
// All pairs: S_a by S_b matrix of `measure` (the cost matrix of d_W, or the d_n distances).
RowMatrixXd chamfer_hausdorff(const ShapeStackView& A, const ShapeStackView& B,
                              ChamferMeasure measure, const ChamferHausdorffOptions& options = {});
RowMatrixXd chamfer_hausdorff(const std::vector<MatrixX3f>& A, const std::vector<MatrixX3f>& B,
                              ChamferMeasure measure, const ChamferHausdorffOptions& options = {});

// Brute-force O(#A #B) double-precision reference of the single-pair form (tests, arapd-bench).
// A: #A by 3, B: #B by 3. Throws InputError when either set is empty.
ChamferHausdorff chamfer_hausdorff_reference(const Eigen::Ref<const MatrixX3d>& A,
                                             const Eigen::Ref<const MatrixX3d>& B);

}  // namespace arapd::geometry
