#include "geometry/kernels/chamfer_hausdorff.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>

#include <nanoflann.hpp>

#include "geometry/core/error.h"
#include "geometry/core/simd_level.h"

namespace arapd::geometry {
namespace {

// A borrowed (#points, 3) float32 row-major array.
struct PointSpan {
  const float* data = nullptr;
  std::size_t size = 0;
};

// nanoflann dataset adaptor over a PointSpan.
struct CloudAdaptor {
  PointSpan points;
  std::size_t kdtree_get_point_count() const { return points.size; }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const { return points.data[3 * i + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using Metric = nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, std::uint32_t>;
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<Metric, CloudAdaptor, 3, std::uint32_t>;

// Queries are answered W at a time: consecutive points of a shape in KD-tree leaf order are
// spatial neighbours, so one traversal serves all of them, and the leaf scans become W-wide
// vector operations (GCC vector extensions). W is one register of the copy's instruction set:
// 16 for AVX-512, 8 for AVX2, 4 for the SSE2 baseline. (One 16-lane width for every copy made the
// AVX2 copy as slow as the baseline, issue 17: GCC lowered the selects and shuffles of 16-lane
// vectors to scalar code without AVX-512, about 6x slower than the AVX-512 copy.)
template <int W>
struct Lanes {
  typedef float F __attribute__((vector_size(4 * W)));
  typedef std::int32_t I __attribute__((vector_size(4 * W)));
};

// One node of the flattened KD-tree: points [begin, end) of the leaf-ordered arrays, the tight
// bounding box of those points, and the children (-1 for a leaf).
struct FlatNode {
  float lo[3], hi[3];
  std::uint32_t begin, end;
  std::int32_t child1, child2;
};

// A block of up to W query points (unused lanes repeat the last point, so they never change a
// maximum) with the best squared distance and neighbour found so far per lane.
template <int W>
struct QueryBlock {
  typename Lanes<W>::F x, y, z;
  typename Lanes<W>::F best;
  typename Lanes<W>::I index;
  float lo[3], hi[3];
  int count;
};

// A set queried many times (the shapes of a cost matrix) has the points inside each leaf ordered
// by midpoint splits down to kOrderLeaf points, so that W consecutive points in leaf order, a
// query block, are spatial neighbours at that grain and their box is tight. (Unordered, the W
// points of a block were any W of a 64-point leaf, with the leaf's box: the 100 x 100 cost matrix
// scanned ~20 % more target points and took 1.3-1.5x longer. The ordering costs about a fifth of
// a tree's build, more than it saves for a set queried once, as in a single pair. Splitting the
// nanoflann tree itself down to 8 points ordered the same and doubled its build. Issue 17.)
constexpr std::uint32_t kOrderLeaf = 8;

// One point set with its KD-tree. nanoflann builds the tree (midpoint split of the widest
// dimension, leaves of at most leaf_size points); it is then flattened with tight per-node
// boxes, and the points are stored in leaf order (ordered inside each leaf with order_leaves),
// which is also the order of the set as a query batch.
class IndexedShape {
 public:
  IndexedShape(PointSpan p, int leaf_size, bool order_leaves) : order_leaves_(order_leaves) {
    const CloudAdaptor adaptor{p};
    const KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size));
    const std::size_t n = p.size;
    x_.resize(n);
    y_.resize(n);
    z_.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      const float* q = p.data + 3 * tree.vAcc[k];
      x_[k] = q[0];
      y_[k] = q[1];
      z_[k] = q[2];
    }
    flatten(tree.root_node, 1);
  }
  IndexedShape(const IndexedShape&) = delete;
  IndexedShape& operator=(const IndexedShape&) = delete;

  std::size_t size() const { return x_.size(); }
  const float* x() const { return x_.data(); }
  const float* y() const { return y_.data(); }
  const float* z() const { return z_.data(); }
  const FlatNode* nodes() const { return nodes_.data(); }
  // Nodes on the longest root-to-leaf path: bounds a depth-first traversal's pending nodes.
  int depth() const { return depth_; }

 private:
  // Orders the points [begin, end) by median splits of the widest extent down to kOrderLeaf.
  void order_leaf(std::uint32_t begin, std::uint32_t end) {
    if (end - begin <= kOrderLeaf) return;
    std::vector<OrderPoint>& p = order_scratch_;
    p.resize(end - begin);
    for (std::uint32_t k = begin; k < end; ++k) p[k - begin] = {{x_[k], y_[k], z_[k]}};
    order_range(p.data(), p.data() + p.size());
    for (std::uint32_t k = begin; k < end; ++k) {
      x_[k] = p[k - begin].c[0];
      y_[k] = p[k - begin].c[1];
      z_[k] = p[k - begin].c[2];
    }
  }
  struct OrderPoint {
    float c[3];
  };
  static void order_range(OrderPoint* first, OrderPoint* last) {
    if (last - first <= std::ptrdiff_t(kOrderLeaf)) return;
    float lo[3] = {first->c[0], first->c[1], first->c[2]}, hi[3] = {lo[0], lo[1], lo[2]};
    for (const OrderPoint* q = first + 1; q < last; ++q) {
      for (int d = 0; d < 3; ++d) {
        lo[d] = std::min(lo[d], q->c[d]);
        hi[d] = std::max(hi[d], q->c[d]);
      }
    }
    int w = 0;
    for (int d = 1; d < 3; ++d) w = hi[d] - lo[d] > hi[w] - lo[w] ? d : w;
    const float cut = 0.5f * (lo[w] + hi[w]);
    OrderPoint* middle =
        std::partition(first, last, [w, cut](const OrderPoint& q) { return q.c[w] < cut; });
    if (middle == first || middle == last) return;  // all on one side: coincident points
    order_range(first, middle);
    order_range(middle, last);
  }

  // Appends the subtree of a nanoflann node at `level` (root 1), pre-order; returns its index.
  template <class Node>
  std::int32_t flatten(const Node* n, int level) {
    const auto id = std::int32_t(nodes_.size());
    nodes_.emplace_back();
    depth_ = std::max(depth_, level);
    if (n->child1 == nullptr && n->child2 == nullptr) {
      FlatNode& f = nodes_[id];
      f.begin = std::uint32_t(n->node_type.lr.left);
      f.end = std::uint32_t(n->node_type.lr.right);
      if (order_leaves_) order_leaf(f.begin, f.end);
      f.child1 = f.child2 = -1;
      f.lo[0] = f.hi[0] = x_[f.begin];
      f.lo[1] = f.hi[1] = y_[f.begin];
      f.lo[2] = f.hi[2] = z_[f.begin];
      for (std::uint32_t k = f.begin + 1; k < f.end; ++k) {
        f.lo[0] = std::min(f.lo[0], x_[k]);
        f.hi[0] = std::max(f.hi[0], x_[k]);
        f.lo[1] = std::min(f.lo[1], y_[k]);
        f.hi[1] = std::max(f.hi[1], y_[k]);
        f.lo[2] = std::min(f.lo[2], z_[k]);
        f.hi[2] = std::max(f.hi[2], z_[k]);
      }
      return id;
    }
    const std::int32_t c1 = flatten(n->child1, level + 1);
    const std::int32_t c2 = flatten(n->child2, level + 1);
    FlatNode& f = nodes_[id];
    const FlatNode &a = nodes_[c1], &b = nodes_[c2];
    f.child1 = c1;
    f.child2 = c2;
    f.begin = a.begin;
    f.end = b.end;
    for (int d = 0; d < 3; ++d) {
      f.lo[d] = std::min(a.lo[d], b.lo[d]);
      f.hi[d] = std::max(a.hi[d], b.hi[d]);
    }
    return id;
  }

  std::vector<float> x_, y_, z_;  // coordinates in leaf order
  std::vector<OrderPoint> order_scratch_;
  bool order_leaves_;
  std::vector<FlatNode> nodes_;  // nodes_[0] is the root
  int depth_ = 0;
};

// Squared distance between two axis-aligned boxes (0 when they overlap).
inline float box_distance_sq(const float* alo, const float* ahi, const float* blo,
                             const float* bhi) {
  float s = 0;
  for (int d = 0; d < 3; ++d) {
    const float g = std::max({0.0f, alo[d] - bhi[d], blo[d] - ahi[d]});
    s += g * g;
  }
  return s;
}

// Fills a block with points [begin, end) of s (end - begin <= W).
template <int W>
__attribute__((always_inline)) inline void load_block(const IndexedShape& s, std::size_t begin,
                                                      std::size_t end, QueryBlock<W>& b) {
  b.count = int(end - begin);
  for (int l = 0; l < W; ++l) {
    const std::size_t k = std::min(begin + std::size_t(l), end - 1);
    b.x[l] = s.x()[k];
    b.y[l] = s.y()[k];
    b.z[l] = s.z()[k];
  }
  for (int d = 0; d < 3; ++d) {
    const float* c = d == 0 ? s.x() + begin : d == 1 ? s.y() + begin : s.z() + begin;
    b.lo[d] = *std::min_element(c, c + b.count);
    b.hi[d] = *std::max_element(c, c + b.count);
  }
}

// Largest lane of v, by halving (log2(W) shuffles). Vectors are passed by reference and never
// returned: their by-value ABI differs between the copies. GCC spells a constant shuffle
// __builtin_shuffle(v, mask), clang __builtin_shufflevector(v, v, lanes...); clang builds this
// file for the fuzzers (scripts/fuzz.sh).
#ifdef __clang__
#define ARAPD_SHUFFLE(v, I, ...) __builtin_shufflevector(v, v, __VA_ARGS__)
#else
#define ARAPD_SHUFFLE(v, I, ...) __builtin_shuffle(v, I{__VA_ARGS__})
#endif
template <int W>
__attribute__((always_inline)) inline float horizontal_max(const typename Lanes<W>::F& v) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  F m = v, s;
  if constexpr (W == 16) {
    s = ARAPD_SHUFFLE(m, I, 8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0);
  } else if constexpr (W == 8) {
    s = ARAPD_SHUFFLE(m, I, 4, 5, 6, 7, 0, 1, 2, 3);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 2, 3, 0, 1, 2, 3, 0, 1);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 1, 0, 1, 0, 1, 0, 1, 0);
  } else {
    static_assert(W == 4, "lane counts 4, 8 and 16");
    s = ARAPD_SHUFFLE(m, I, 2, 3, 0, 1);
    m = m > s ? m : s;
    s = ARAPD_SHUFFLE(m, I, 1, 0, 1, 0);
  }
  m = m > s ? m : s;
  return m[0];
}
#undef ARAPD_SHUFFLE

// True when the box of `node` is within some lane's best distance: the exact per-lane test that
// the coarse block-to-box test of the traversal cannot make.
template <int W>
__attribute__((always_inline)) inline bool any_lane_reaches(const QueryBlock<W>& b,
                                                            const FlatNode& node) {
  using F = typename Lanes<W>::F;
  const F zero = {};
  F gap_sq = {};
  const F* coord[3] = {&b.x, &b.y, &b.z};
  for (int d = 0; d < 3; ++d) {
    const F below = node.lo[d] - *coord[d], above = *coord[d] - node.hi[d];
    F g = below > above ? below : above;
    g = g > zero ? g : zero;
    gap_sq += g * g;
  }
  const F slack = b.best - gap_sq;  // > 0 where the lane may find a closer point
  return horizontal_max<W>(slack) > 0.0f;
}

// All lanes against the points [begin, end) of t: the hot loop (no branches).
template <int W>
__attribute__((always_inline)) inline void scan_leaf(QueryBlock<W>& b, const IndexedShape& t,
                                                     std::uint32_t begin, std::uint32_t end) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  const float* tx = t.x();
  const float* ty = t.y();
  const float* tz = t.z();
  F best = b.best;
  I index = b.index;
  for (std::uint32_t k = begin; k < end; ++k) {
    const F dx = b.x - tx[k], dy = b.y - ty[k], dz = b.z - tz[k];
    const F d = dx * dx + dy * dy + dz * dz;
    const I closer = d < best;
    best = closer ? d : best;
    index = closer ? I{} + std::int32_t(k) : index;
  }
  b.best = best;
  b.index = index;
}

// The pending nodes of a depth-first traversal (box distance, node) in a fixed buffer: a pop
// pushes at most two children, so depth + 1 entries suffice. (A std::vector's emplace_back, not
// inlined, was 3 % of the cost matrix and its traversal ~25 % slower. Issue 17.)
class NodeStack {
 public:
  void reserve(int depth) {
    if (int(item_.size()) < depth + 1) item_.resize(std::size_t(depth + 1));
  }
  void clear() { size_ = 0; }
  bool empty() const { return size_ == 0; }
  void push(float d_sq, std::int32_t id) { item_[std::size_t(size_++)] = {d_sq, id}; }
  std::pair<float, std::int32_t> pop() { return item_[std::size_t(--size_)]; }

 private:
  std::vector<std::pair<float, std::int32_t>> item_;
  int size_ = 0;
};

// Exact nearest neighbour in t of every lane of b: depth-first over the tree, nearer child first;
// a subtree is pruned when its box is farther from the block's box than the worst lane's best
// (cheap, scalar), or farther from every lane than that lane's best (exact, one vector test).
template <int W>
__attribute__((always_inline)) inline void nearest(QueryBlock<W>& b, const IndexedShape& t,
                                                   NodeStack& stack) {
  b.best = typename Lanes<W>::F{} + std::numeric_limits<float>::infinity();
  b.index = typename Lanes<W>::I{};
  const FlatNode* nodes = t.nodes();
  float worst = std::numeric_limits<float>::infinity();
  stack.clear();
  stack.push(0.0f, 0);
  while (!stack.empty()) {
    const auto [d_sq, id] = stack.pop();
    if (d_sq >= worst) continue;
    const FlatNode& node = nodes[id];
    if (!any_lane_reaches(b, node)) continue;
    if (node.child1 < 0) {
      scan_leaf(b, t, node.begin, node.end);
      worst = horizontal_max<W>(b.best);
      continue;
    }
    const FlatNode& c1 = nodes[node.child1];
    const FlatNode& c2 = nodes[node.child2];
    const float d1 = box_distance_sq(b.lo, b.hi, c1.lo, c1.hi);
    const float d2 = box_distance_sq(b.lo, b.hi, c2.lo, c2.hi);
    // Push the farther child first so the nearer one is searched first.
    if (d1 <= d2) {
      if (d2 < worst) stack.push(d2, node.child2);
      if (d1 < worst) stack.push(d1, node.child1);
    } else {
      if (d1 < worst) stack.push(d1, node.child1);
      if (d2 < worst) stack.push(d2, node.child2);
    }
  }
}

// NN statistics of points [begin, end) of `queries` against the set `target`. Inlined into one
// copy per instruction set below (no -march flags in this project).
template <int W>
__attribute__((always_inline)) inline DirectedDistanceSums query_points_body(
    const IndexedShape& target, const IndexedShape& queries, std::size_t begin, std::size_t end) {
  DirectedDistanceSums s;
  QueryBlock<W> b;
  NodeStack stack;
  stack.reserve(target.depth());
  const float* tx = target.x();
  const float* ty = target.y();
  const float* tz = target.z();
  for (std::size_t k = begin; k < end; k += W) {
    load_block<W>(queries, k, std::min(end, k + W), b);
    nearest(b, target, stack);
    // Re-evaluate each winner in double so only the choice of neighbour is float32.
    for (int l = 0; l < b.count; ++l) {
      const auto j = std::uint32_t(b.index[l]);
      const double dx = double(b.x[l]) - double(tx[j]);
      const double dy = double(b.y[l]) - double(ty[j]);
      const double dz = double(b.z[l]) - double(tz[j]);
      const double d_sq = dx * dx + dy * dy + dz * dz;
      const double d = std::sqrt(d_sq);
      s.sum += d;
      s.sum_sq += d_sq;
      s.max = std::max(s.max, d);
    }
  }
  s.count = end - begin;
  return s;
}

__attribute__((target("avx512f"))) DirectedDistanceSums query_points_avx512(
    const IndexedShape& target, const IndexedShape& queries, std::size_t begin, std::size_t end) {
  return query_points_body<16>(target, queries, begin, end);
}

__attribute__((target("avx2"))) DirectedDistanceSums query_points_avx2(const IndexedShape& target,
                                                                       const IndexedShape& queries,
                                                                       std::size_t begin,
                                                                       std::size_t end) {
  return query_points_body<8>(target, queries, begin, end);
}

DirectedDistanceSums query_points_generic(const IndexedShape& target, const IndexedShape& queries,
                                          std::size_t begin, std::size_t end) {
  return query_points_body<4>(target, queries, begin, end);
}

// The copy for `level` (best_simd_level(): the CPU's best, capped by ARAPD_ISA; read by the
// caller outside its parallel region, where an InputError for a bad ARAPD_ISA can propagate).
DirectedDistanceSums query_points(SimdLevel level, const IndexedShape& target,
                                  const IndexedShape& queries, std::size_t begin, std::size_t end) {
  switch (level) {
    case SimdLevel::kAvx512:
      return query_points_avx512(target, queries, begin, end);
    case SimdLevel::kAvx2:
      return query_points_avx2(target, queries, begin, end);
    case SimdLevel::kDefault:
      break;
  }
  return query_points_generic(target, queries, begin, end);
}

using Shapes = std::vector<std::unique_ptr<IndexedShape>>;

void check_points(PointSpan p, const std::string& what) {
  if (p.size == 0) throw InputError(what + ": empty point set (expected at least one point)");
  if (p.data == nullptr) throw InputError(what + ": null data pointer");
  for (std::size_t i = 0; i < 3 * p.size; ++i) {
    if (!std::isfinite(p.data[i])) {
      throw InputError(what + ": non-finite coordinate at point " + std::to_string(i / 3));
    }
  }
}

std::vector<PointSpan> spans(const ShapeStackView& s, const std::string& what) {
  if (s.num_shapes < 0 || s.num_points < 0) {
    throw InputError(what + ": negative shape stack dimensions");
  }
  std::vector<PointSpan> out;
  for (std::int64_t k = 0; k < s.num_shapes; ++k) {
    out.push_back({s.data == nullptr ? nullptr : s.shape(k), std::size_t(s.num_points)});
  }
  return out;
}

std::vector<PointSpan> spans(const std::vector<MatrixX3f>& s) {
  std::vector<PointSpan> out;
  for (const MatrixX3f& m : s) out.push_back({m.data(), std::size_t(m.rows())});
  return out;
}

PointSpan span(const Eigen::Ref<const MatrixX3f>& m) {
  // Ref of a row-major X by 3 matrix may still carry an outer stride; only dense rows are usable.
  if (m.rows() > 1 && m.outerStride() != 3) {
    throw InputError("point set: rows must be contiguous (outer stride 3)");
  }
  return {m.data(), std::size_t(m.rows())};
}

int thread_count(const ChamferHausdorffOptions& o) {
  return o.num_threads > 0 ? o.num_threads : omp_get_max_threads();
}

// Builds trees for the sets marked in `needed` (all when empty), in parallel; order_leaves for
// sets that will be queried more than once (see kOrderLeaf).
Shapes build(const std::vector<PointSpan>& sets, const std::vector<char>& needed,
             const ChamferHausdorffOptions& o, const std::string& what, bool order_leaves) {
  if (o.leaf_size < 1) throw InputError("ChamferHausdorffOptions::leaf_size must be >= 1");
  const auto n = static_cast<std::int64_t>(sets.size());
  for (std::int64_t k = 0; k < n; ++k) {
    if (needed.empty() || needed[k]) check_points(sets[k], what + " shape " + std::to_string(k));
  }
  Shapes out(sets.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(o))
  for (std::int64_t k = 0; k < n; ++k) {
    if (needed.empty() || needed[k])
      out[k] = std::make_unique<IndexedShape>(sets[k], o.leaf_size, order_leaves);
  }
  return out;
}

// One directed job: all points of `queries` against the tree of `target`.
struct Job {
  const IndexedShape* queries;
  const IndexedShape* target;
};

// Runs the jobs (grouped by target tree so a thread keeps one tree hot in cache). Large query
// sets are cut into fixed-size chunks so the result does not depend on the thread count.
std::vector<DirectedDistanceSums> run(const std::vector<Job>& jobs,
                                      const ChamferHausdorffOptions& o) {
  constexpr std::size_t kChunk = 8192;
  struct Piece {
    std::size_t job, begin, end;
  };
  std::vector<Piece> pieces;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    const std::size_t m = jobs[j].queries->size();
    for (std::size_t b = 0; b < m; b += kChunk) pieces.push_back({j, b, std::min(m, b + kChunk)});
  }
  std::vector<DirectedDistanceSums> partial(pieces.size());
  const auto np = static_cast<std::int64_t>(pieces.size());
  const SimdLevel level = best_simd_level();
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(o))
  for (std::int64_t p = 0; p < np; ++p) {
    const Job& job = jobs[pieces[p].job];
    partial[p] = query_points(level, *job.target, *job.queries, pieces[p].begin, pieces[p].end);
  }
  std::vector<DirectedDistanceSums> out(jobs.size());
  for (std::size_t p = 0; p < pieces.size(); ++p) out[pieces[p].job].merge(partial[p]);
  return out;
}

}  // namespace

ChamferHausdorff chamfer_hausdorff_from_sums(const DirectedDistanceSums& ab,
                                             const DirectedDistanceSums& ba) {
  ChamferHausdorff r;
  r.mean_a_to_b = ab.sum / double(ab.count);
  r.mean_b_to_a = ba.sum / double(ba.count);
  r.mean_sq_a_to_b = ab.sum_sq / double(ab.count);
  r.mean_sq_b_to_a = ba.sum_sq / double(ba.count);
  r.hausdorff_a_to_b = ab.max;
  r.hausdorff_b_to_a = ba.max;
  r.chamfer = r.mean_a_to_b + r.mean_b_to_a;
  r.chamfer_squared = r.mean_sq_a_to_b + r.mean_sq_b_to_a;
  r.hausdorff = std::max(r.hausdorff_a_to_b, r.hausdorff_b_to_a);
  return r;
}

double chamfer_measure(const ChamferHausdorff& r, ChamferMeasure m) {
  switch (m) {
    case ChamferMeasure::kChamfer:
      return r.chamfer;
    case ChamferMeasure::kChamferSquared:
      return r.chamfer_squared;
    case ChamferMeasure::kHausdorff:
      return r.hausdorff;
  }
  return r.chamfer;
}

struct ChamferHausdorffSolver::Impl {
  ChamferHausdorffOptions options;
  Shapes reference;
  std::vector<PointSpan> reference_input;  // where the reference came from (to spot A = B)

  // A precomputed collection serves many solves, so its leaves are ordered.
  void precompute(const std::vector<PointSpan>& sets) {
    reference = build(sets, {}, options, "reference collection", true);
    reference_input = sets;
  }

  bool is_reference(const std::vector<PointSpan>& A) const {
    return A.size() == reference_input.size() &&
           std::equal(A.begin(), A.end(), reference_input.begin(),
                      [](const PointSpan& p, const PointSpan& q) {
                        return p.data == q.data && p.size == q.size;
                      });
  }

  std::vector<ChamferHausdorff> pairs(const std::vector<PointSpan>& A,
                                      const std::vector<ShapePair>& pairs) const {
    std::vector<char> needed(A.size(), 0);
    for (const ShapePair& p : pairs) {
      if (p.a < 0 || std::size_t(p.a) >= A.size() || p.b < 0 ||
          std::size_t(p.b) >= reference.size()) {
        throw InputError("shape pair (" + std::to_string(p.a) + ", " + std::to_string(p.b) +
                         ") out of range: query collection has " + std::to_string(A.size()) +
                         " shapes, reference collection " + std::to_string(reference.size()));
      }
      needed[p.a] = 1;
    }
    // Order the query sets when they are used twice on average.
    const auto used = std::size_t(std::count(needed.begin(), needed.end(), 1));
    const Shapes queries = build(A, needed, options, "query collection", pairs.size() >= 2 * used);
    std::vector<Job> jobs;
    for (const ShapePair& p : pairs) {
      jobs.push_back({queries[p.a].get(), reference[p.b].get()});
      jobs.push_back({reference[p.b].get(), queries[p.a].get()});
    }
    const std::vector<DirectedDistanceSums> sums = run(jobs, options);
    std::vector<ChamferHausdorff> out(pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k)
      out[k] = chamfer_hausdorff_from_sums(sums[2 * k], sums[2 * k + 1]);
    return out;
  }

  // The reference collection against itself: S_b^2 - S_b directed jobs (each serves two
  // entries), zero diagonal, exactly symmetric.
  RowMatrixXd self_pairs(ChamferMeasure measure) const {
    const std::size_t s = reference.size();
    std::vector<Job> jobs;
    jobs.reserve(s * s);
    for (std::size_t b = 0; b < s; ++b) {
      for (std::size_t a = 0; a < s; ++a) {
        if (a != b) jobs.push_back({reference[a].get(), reference[b].get()});
      }
    }
    const std::vector<DirectedDistanceSums> sums = run(jobs, options);
    // sums of job (a -> b), b-major with the diagonal left out.
    auto directed = [&](std::size_t a, std::size_t b) -> const DirectedDistanceSums& {
      return sums[b * (s - 1) + (a < b ? a : a - 1)];
    };
    RowMatrixXd out = RowMatrixXd::Zero(s, s);
    for (std::size_t a = 0; a < s; ++a) {
      for (std::size_t b = a + 1; b < s; ++b) {
        out(a, b) = out(b, a) =
            chamfer_measure(chamfer_hausdorff_from_sums(directed(a, b), directed(b, a)), measure);
      }
    }
    return out;
  }

  RowMatrixXd all_pairs(const std::vector<PointSpan>& A, ChamferMeasure measure) const {
    if (is_reference(A)) return self_pairs(measure);
    const Shapes queries = build(A, {}, options, "query collection", reference.size() > 1);
    const std::size_t sa = queries.size(), sb = reference.size();
    // Grouped by tree: first every A shape against each B tree, then every B shape against
    // each A tree.
    std::vector<Job> jobs;
    jobs.reserve(2 * sa * sb);
    for (std::size_t b = 0; b < sb; ++b) {
      for (std::size_t a = 0; a < sa; ++a) jobs.push_back({queries[a].get(), reference[b].get()});
    }
    for (std::size_t a = 0; a < sa; ++a) {
      for (std::size_t b = 0; b < sb; ++b) jobs.push_back({reference[b].get(), queries[a].get()});
    }
    const std::vector<DirectedDistanceSums> sums = run(jobs, options);
    RowMatrixXd out(sa, sb);
    for (std::size_t a = 0; a < sa; ++a) {
      for (std::size_t b = 0; b < sb; ++b) {
        out(a, b) = chamfer_measure(
            chamfer_hausdorff_from_sums(sums[b * sa + a], sums[sa * sb + a * sb + b]), measure);
      }
    }
    return out;
  }
};

ChamferHausdorffSolver::ChamferHausdorffSolver(const ChamferHausdorffOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
}
ChamferHausdorffSolver::~ChamferHausdorffSolver() = default;
ChamferHausdorffSolver::ChamferHausdorffSolver(ChamferHausdorffSolver&&) noexcept = default;
ChamferHausdorffSolver& ChamferHausdorffSolver::operator=(ChamferHausdorffSolver&&) noexcept =
    default;

void ChamferHausdorffSolver::precompute(const ShapeStackView& B) {
  impl_->precompute(spans(B, "reference collection"));
}
void ChamferHausdorffSolver::precompute(const std::vector<MatrixX3f>& B) {
  impl_->precompute(spans(B));
}
void ChamferHausdorffSolver::precompute(const Eigen::Ref<const MatrixX3f>& B) {
  impl_->precompute({span(B)});
}

Index ChamferHausdorffSolver::num_shapes() const {
  return static_cast<Index>(impl_->reference.size());
}

ChamferHausdorff ChamferHausdorffSolver::solve(const Eigen::Ref<const MatrixX3f>& A,
                                               Index b) const {
  return impl_->pairs({span(A)}, {{0, b}}).front();
}
std::vector<ChamferHausdorff> ChamferHausdorffSolver::solve(
    const ShapeStackView& A, const std::vector<ShapePair>& pairs) const {
  return impl_->pairs(spans(A, "query collection"), pairs);
}
std::vector<ChamferHausdorff> ChamferHausdorffSolver::solve(
    const std::vector<MatrixX3f>& A, const std::vector<ShapePair>& pairs) const {
  return impl_->pairs(spans(A), pairs);
}
RowMatrixXd ChamferHausdorffSolver::solve(ChamferMeasure measure) const {
  return impl_->self_pairs(measure);
}
RowMatrixXd ChamferHausdorffSolver::solve(const ShapeStackView& A, ChamferMeasure measure) const {
  return impl_->all_pairs(spans(A, "query collection"), measure);
}
RowMatrixXd ChamferHausdorffSolver::solve(const std::vector<MatrixX3f>& A,
                                          ChamferMeasure measure) const {
  return impl_->all_pairs(spans(A), measure);
}

ChamferHausdorff chamfer_hausdorff(const Eigen::Ref<const MatrixX3f>& A,
                                   const Eigen::Ref<const MatrixX3f>& B,
                                   const ChamferHausdorffOptions& options) {
  // Each set is queried once: no leaf ordering (see kOrderLeaf).
  const Shapes b = build({span(B)}, {}, options, "reference collection", false);
  const Shapes a = build({span(A)}, {}, options, "query collection", false);
  const std::vector<DirectedDistanceSums> sums =
      run({{a[0].get(), b[0].get()}, {b[0].get(), a[0].get()}}, options);
  return chamfer_hausdorff_from_sums(sums[0], sums[1]);
}

std::vector<ChamferHausdorff> chamfer_hausdorff(const ShapeStackView& A, const ShapeStackView& B,
                                                const std::vector<ShapePair>& pairs,
                                                const ChamferHausdorffOptions& options) {
  ChamferHausdorffSolver solver(options);
  solver.precompute(B);
  return solver.solve(A, pairs);
}

std::vector<ChamferHausdorff> chamfer_hausdorff(const std::vector<MatrixX3f>& A,
                                                const std::vector<MatrixX3f>& B,
                                                const std::vector<ShapePair>& pairs,
                                                const ChamferHausdorffOptions& options) {
  ChamferHausdorffSolver solver(options);
  solver.precompute(B);
  return solver.solve(A, pairs);
}

RowMatrixXd chamfer_hausdorff(const ShapeStackView& A, const ShapeStackView& B,
                              ChamferMeasure measure, const ChamferHausdorffOptions& options) {
  ChamferHausdorffSolver solver(options);
  solver.precompute(B);
  return solver.solve(A, measure);
}

RowMatrixXd chamfer_hausdorff(const std::vector<MatrixX3f>& A, const std::vector<MatrixX3f>& B,
                              ChamferMeasure measure, const ChamferHausdorffOptions& options) {
  ChamferHausdorffSolver solver(options);
  solver.precompute(B);
  return solver.solve(A, measure);
}

ChamferHausdorff chamfer_hausdorff_reference(const Eigen::Ref<const MatrixX3d>& A,
                                             const Eigen::Ref<const MatrixX3d>& B) {
  if (A.rows() == 0 || B.rows() == 0) {
    throw InputError("chamfer_hausdorff_reference: empty point set (A has " +
                     std::to_string(A.rows()) + " points, B " + std::to_string(B.rows()) + ")");
  }
  // d(x, Y) for every row x of X, by exhaustive search.
  auto directed = [](const Eigen::Ref<const MatrixX3d>& X, const Eigen::Ref<const MatrixX3d>& Y) {
    const Eigen::Index n = X.rows();
    std::vector<double> d_sq(n);
#pragma omp parallel for schedule(static)
    for (Eigen::Index i = 0; i < n; ++i) {
      double best = (X.row(i) - Y.row(0)).squaredNorm();
      for (Eigen::Index j = 1; j < Y.rows(); ++j) {
        best = std::min(best, (X.row(i) - Y.row(j)).squaredNorm());
      }
      d_sq[i] = best;
    }
    DirectedDistanceSums s;
    for (double v : d_sq) {
      s.sum += std::sqrt(v);
      s.sum_sq += v;
      s.max = std::max(s.max, std::sqrt(v));
    }
    s.count = std::size_t(n);
    return s;
  };
  return chamfer_hausdorff_from_sums(directed(A, B), directed(B, A));
}

}  // namespace arapd::geometry
