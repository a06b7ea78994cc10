#include "geometry/kernels/optimal_transport.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

#include <lemon/network_simplex.h>
#include <lemon/static_graph.h>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

using Simplex = lemon::NetworkSimplex<lemon::StaticDigraph, int, double>;

Simplex::PivotRule lemon_rule(OtPivotRule r) {
  switch (r) {
    case OtPivotRule::kBlockSearch:
      return Simplex::BLOCK_SEARCH;
    case OtPivotRule::kFirstEligible:
      return Simplex::FIRST_ELIGIBLE;
    case OtPivotRule::kBestEligible:
      return Simplex::BEST_ELIGIBLE;
    case OtPivotRule::kCandidateList:
      return Simplex::CANDIDATE_LIST;
    case OtPivotRule::kAlteringList:
      return Simplex::ALTERING_LIST;
  }
  return Simplex::BLOCK_SEARCH;
}

// The arcs of one subproblem: the sinks of source i are sinks[offsets[i] .. offsets[i+1]),
// ascending (empty sinks means the complete graph).
struct ArcSet {
  std::vector<std::int64_t> offsets;
  std::vector<int> sinks;
};

// Optimal flow of one subproblem: non-zero flows and the dual potentials (sources 0..n-1, sinks
// n..n+m-1), LEMON's convention: reduced cost C_ij + pi_i - pi_(n+j) >= 0 at optimality.
struct FlowSolution {
  std::vector<std::pair<std::pair<int, int>, int>> flows;  // ((i, j), flow)
  std::vector<double> pi;
};

FlowSolution solve_flow(const Eigen::Ref<const RowMatrixXd>& C, const ArcSet* arcs, int supply,
                        int demand, const OptimalTransportOptions& options) {
  const int n = int(C.rows()), m = int(C.cols());
  // StaticDigraph numbers arcs in the order of the (source-sorted) arc list.
  std::vector<std::pair<int, int>> list;
  if (arcs == nullptr) {
    list.reserve(std::size_t(n) * std::size_t(m));
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) list.emplace_back(i, n + j);
    }
  } else {
    list.reserve(arcs->sinks.size());
    for (int i = 0; i < n; ++i) {
      for (std::int64_t k = arcs->offsets[i]; k < arcs->offsets[i + 1]; ++k) {
        list.emplace_back(i, n + arcs->sinks[std::size_t(k)]);
      }
    }
  }
  lemon::StaticDigraph graph;
  graph.build(n + m, list.begin(), list.end());
  lemon::StaticDigraph::ArcMap<double> cost(graph);
  for (std::size_t a = 0; a < list.size(); ++a) {
    cost[graph.arc(int(a))] = C(list[a].first, list[a].second - n);
  }
  lemon::StaticDigraph::NodeMap<int> supplies(graph);
  for (int v = 0; v < n; ++v) supplies[graph.node(v)] = supply;
  for (int v = 0; v < m; ++v) supplies[graph.node(n + v)] = -demand;

  Simplex simplex(graph, options.arc_mixing);
  simplex.costMap(cost).supplyMap(supplies);
  const Simplex::ProblemType status = simplex.run(lemon_rule(options.pivot));
  if (status != Simplex::OPTIMAL) {
    // Balanced supplies with a feasible plan among the arcs and no capacities are always
    // feasible and bounded, so this is a bug, not bad input.
    throw std::runtime_error(std::string("optimal_transport: LEMON network simplex returned ") +
                             (status == Simplex::INFEASIBLE ? "INFEASIBLE" : "UNBOUNDED") +
                             " on a " + std::to_string(n) + " by " + std::to_string(m) +
                             " problem with " + std::to_string(list.size()) + " arcs");
  }
  FlowSolution out;
  for (std::size_t a = 0; a < list.size(); ++a) {
    const int f = simplex.flow(graph.arc(int(a)));
    if (f != 0) out.flows.push_back({{list[a].first, list[a].second - n}, f});
  }
  out.pi.resize(std::size_t(n + m));
  for (int v = 0; v < n + m; ++v) out.pi[std::size_t(v)] = simplex.potential(graph.node(v));
  return out;
}

// Initial arc set: the k cheapest sinks of each source, the k cheapest sources of each sink,
// and the north-west-corner plan (a feasible flow, so every subproblem is feasible). Ties at the
// k-th cost may add a few more; any superset is as exact. Both passes read C row by row: a source
// takes its k-th smallest cost from a copy of its row, and every sink keeps its k cheapest
// sources so far (sorted, with their k-th cost in one array the row pass compares against).
// (Per-source index sorts with indirect compares and a column-by-column pass over C took 73 ms of
// a 0.39 s solve at 2000 x 2000; issue 17.)
std::vector<std::vector<int>> initial_arcs(const Eigen::Ref<const RowMatrixXd>& C, int k,
                                           int supply, int demand) {
  const int n = int(C.rows()), m = int(C.cols());
  std::vector<std::vector<int>> rows(static_cast<std::size_t>(n));
#pragma omp parallel
  {
    std::vector<double> row(static_cast<std::size_t>(m));
#pragma omp for schedule(static)
    for (int i = 0; i < n; ++i) {
      const double* c = C.data() + std::int64_t(i) * C.outerStride();
      std::copy(c, c + m, row.begin());
      std::nth_element(row.begin(), row.begin() + (k - 1), row.end());
      const double kth = row[std::size_t(k - 1)];
      for (int j = 0; j < m; ++j) {
        if (c[j] <= kth) rows[std::size_t(i)].push_back(j);
      }
    }
  }
  // Sink j's k cheapest sources so far: costs best[j k ..] ascending, sources in who[j k ..].
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> best(std::size_t(m) * std::size_t(k), inf), kth(std::size_t(m), inf);
  std::vector<int> who(std::size_t(m) * std::size_t(k), -1);
  for (int i = 0; i < n; ++i) {
    const double* c = C.data() + std::int64_t(i) * C.outerStride();
    for (int j = 0; j < m; ++j) {
      if (!(c[j] < kth[std::size_t(j)])) continue;
      double* b = best.data() + std::size_t(j) * std::size_t(k);
      int* w = who.data() + std::size_t(j) * std::size_t(k);
      int r = k - 1;
      for (; r > 0 && b[r - 1] > c[j]; --r) {
        b[r] = b[r - 1];
        w[r] = w[r - 1];
      }
      b[r] = c[j];
      w[r] = i;
      kth[std::size_t(j)] = b[k - 1];
    }
  }
  for (int j = 0; j < m; ++j) {
    for (int r = 0; r < k; ++r) {
      const int i = who[std::size_t(j) * std::size_t(k) + std::size_t(r)];
      if (i >= 0) rows[std::size_t(i)].push_back(j);
    }
  }
  // North-west corner: walk the plan matrix from (0, 0), exhausting a source or a sink per step.
  int i = 0, j = 0;
  std::int64_t left_i = supply, left_j = demand;
  while (i < n && j < m) {
    rows[i].push_back(j);
    const std::int64_t f = std::min(left_i, left_j);
    left_i -= f;
    left_j -= f;
    if (left_i == 0 && ++i < n) left_i = supply;
    if (left_j == 0 && ++j < m) left_j = demand;
  }
  for (auto& r : rows) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return rows;
}

ArcSet pack(const std::vector<std::vector<int>>& rows) {
  ArcSet a;
  a.offsets.assign(rows.size() + 1, 0);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    a.offsets[i + 1] = a.offsets[i] + std::int64_t(rows[i].size());
  }
  a.sinks.reserve(std::size_t(a.offsets.back()));
  for (const auto& r : rows) a.sinks.insert(a.sinks.end(), r.begin(), r.end());
  return a;
}

// Pricing: for each source, the (up to `per_row`) most negative reduced costs of arcs not yet in
// the set. Returns false when none is below -tolerance (the current duals are optimal).
bool price(const Eigen::Ref<const RowMatrixXd>& C, const std::vector<double>& pi, double tolerance,
           int per_row, std::vector<std::vector<int>>& rows) {
  const int n = int(C.rows()), m = int(C.cols());
  bool any = false;
#pragma omp parallel for schedule(dynamic, 16) reduction(|| : any)
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> neg;
    const double pi_i = pi[std::size_t(i)];
    const double* c = C.data() + std::int64_t(i) * C.outerStride();
    for (int j = 0; j < m; ++j) {
      // Same expression and order as LEMON's pivot test (cost + pi_source - pi_target).
      const double rc = c[j] + pi_i - pi[std::size_t(n + j)];
      if (rc < -tolerance) neg.emplace_back(rc, j);
    }
    std::vector<int>& r = rows[std::size_t(i)];
    // Arcs already in the set are optimal for the subproblem (rc >= 0 in LEMON's own arithmetic),
    // so they never appear here; the check guards against a repeated arc all the same.
    neg.erase(std::remove_if(
                  neg.begin(), neg.end(),
                  [&](const auto& e) { return std::binary_search(r.begin(), r.end(), e.second); }),
              neg.end());
    if (neg.empty()) continue;
    any = true;
    if (int(neg.size()) > per_row) {
      std::nth_element(neg.begin(), neg.begin() + (per_row - 1), neg.end());
      neg.resize(std::size_t(per_row));
    }
    for (const auto& e : neg) r.push_back(e.second);
    std::sort(r.begin(), r.end());
  }
  return any;
}

// Shortest augmenting paths for the square problem (an assignment) on a sparse arc set, with
// duals u (rows) and v (columns): reduced cost r_ij = C_ij - u_i - v_j >= 0 on every arc of the
// set, 0 on assigned arcs (complementary slackness). Each free row is joined to the assignment by
// the shortest path in reduced costs (Dijkstra over the set's arcs: row -> column by an arc,
// column -> its assigned row for free) that ends at a free column; the duals are then updated as
// in Crouse (2016) / scipy's linear_sum_assignment, which keeps both invariants. The state
// survives between pricing rounds (see reopen()).
class SparseAssignment {
 public:
  SparseAssignment(const Eigen::Ref<const RowMatrixXd>& C,
                   const std::vector<std::vector<int>>& rows)
      : C_(C),
        rows_(rows),
        n_(int(C.rows())),
        u_(std::size_t(n_), 0.0),
        v_(std::size_t(n_), std::numeric_limits<double>::infinity()),
        col4row_(std::size_t(n_), -1),
        row4col_(std::size_t(n_), -1),
        dist_(std::size_t(n_), std::numeric_limits<double>::infinity()),
        pred_(std::size_t(n_), -1),
        scanned_(std::size_t(n_), 0) {
    rebuild();
    // Column reduction, then row reduction (Jonker & Volgenant's start): v_j is the cheapest arc
    // into j, u_i the cheapest reduced arc out of i; a row whose tight arc reaches a free column
    // takes it.
    for (std::int64_t a = 0; a < off_.back(); ++a)
      v_[std::size_t(col_[std::size_t(a)])] =
          std::min(v_[std::size_t(col_[std::size_t(a)])], cost_[std::size_t(a)]);
    for (int j = 0; j < n_; ++j)
      if (!std::isfinite(v_[std::size_t(j)])) v_[std::size_t(j)] = 0;  // no arc yet: any value
    for (int i = 0; i < n_; ++i) {
      double best = std::numeric_limits<double>::infinity();
      int best_j = -1;
      for (std::int64_t a = off_[std::size_t(i)]; a < off_[std::size_t(i) + 1]; ++a) {
        const int j = col_[std::size_t(a)];
        const double r = cost_[std::size_t(a)] - v_[std::size_t(j)];
        if (r < best || (r == best && row4col_[std::size_t(j)] < 0)) {
          best = r;
          best_j = j;
        }
      }
      if (best_j >= 0 && row4col_[std::size_t(best_j)] < 0) assign(i, best_j);
    }
    augmenting_row_reduction();
    augmenting_row_reduction();
    // Every row's dual is its smallest reduced cost, which its assigned arc attains.
    for (int i = 0; i < n_; ++i) u_[std::size_t(i)] = row_minimum(i);
  }

  // One pass of Jonker & Volgenant's augmenting row reduction (an auction step): a free row takes
  // its cheapest column (reduced by v), lowering that column's v by the gap to its second
  // cheapest so it stays the row's cheapest; a row it displaces goes on at once when the column
  // became strictly cheaper, else waits for the next pass. Rows that end assigned hold a
  // cheapest arc (v only ever drops, which makes the other rows' arcs dearer), so setting every
  // u_i to its row minimum afterwards gives reduced costs >= 0 and tight assigned arcs.
  void augmenting_row_reduction() {
    std::vector<int> free_rows;
    for (int i = 0; i < n_; ++i)
      if (col4row_[std::size_t(i)] < 0) free_rows.push_back(i);
    // Each strict displacement lowers a v by a positive gap; the cap guards against long chains
    // of tiny gaps. Rows still free afterwards are joined by shortest paths.
    std::int64_t budget = 8 * std::int64_t(n_) + 64;
    for (std::size_t k = 0; k < free_rows.size() && budget > 0; --budget) {
      const int i = free_rows[k++];
      double u1 = std::numeric_limits<double>::infinity(), u2 = u1;
      int j1 = -1, j2 = -1;
      for (std::int64_t a = off_[std::size_t(i)]; a < off_[std::size_t(i) + 1]; ++a) {
        const int j = col_[std::size_t(a)];
        const double r = cost_[std::size_t(a)] - v_[std::size_t(j)];
        if (r < u1) {
          u2 = u1;
          j2 = j1;
          u1 = r;
          j1 = j;
        } else if (r < u2) {
          u2 = r;
          j2 = j;
        }
      }
      if (j1 < 0) continue;
      int target = j1;
      const bool strict = u1 < u2 && std::isfinite(u2);
      if (strict) {
        v_[std::size_t(j1)] -= u2 - u1;
      } else if (row4col_[std::size_t(j1)] >= 0 && j2 >= 0) {
        target = j2;  // a tie: take the other cheapest column
      }
      const int displaced = row4col_[std::size_t(target)];
      if (displaced >= 0) col4row_[std::size_t(displaced)] = -1;
      assign(i, target);
      if (displaced >= 0 && strict) free_rows[--k] = displaced;  // else: free until next pass
    }
  }

  // Joins every free row; false if some row has no augmenting path (the set has no perfect
  // matching, which the north-west-corner arcs rule out).
  bool augment_free_rows() {
    for (int i = 0; i < n_; ++i)
      if (col4row_[std::size_t(i)] < 0 && !augment(i)) return false;
    return true;
  }

  // The arcs of the set with their costs, row by row, for Dijkstra (reading C at each arc's
  // (i, j) missed the cache on most arcs of a 2000 x 2000 matrix). Called after arcs are added.
  void rebuild() {
    off_.assign(std::size_t(n_) + 1, 0);
    for (int i = 0; i < n_; ++i)
      off_[std::size_t(i) + 1] = off_[std::size_t(i)] + std::int64_t(rows_[std::size_t(i)].size());
    col_.resize(std::size_t(off_.back()));
    cost_.resize(std::size_t(off_.back()));
    for (int i = 0; i < n_; ++i) {
      std::int64_t a = off_[std::size_t(i)];
      for (int j : rows_[std::size_t(i)]) {
        col_[std::size_t(a)] = j;
        cost_[std::size_t(a++)] = C_(i, j);
      }
    }
  }

  // Row i gained arcs (after rebuild()): its dual drops to its smallest reduced cost over all
  // its arcs (every arc stays >= 0), and if its assigned arc is then no longer tight the row is
  // freed.
  void reopen(int i) {
    const double best = row_minimum(i);
    if (!(best < u_[std::size_t(i)])) return;
    u_[std::size_t(i)] = best;
    const int j = col4row_[std::size_t(i)];
    if (j >= 0 && C_(i, j) - v_[std::size_t(j)] > best) {
      row4col_[std::size_t(j)] = -1;
      col4row_[std::size_t(i)] = -1;
    }
  }

  // LEMON's potentials for price(): pi_i = -u_i, pi_(n+j) = v_j (C_ij + pi_i - pi_(n+j) = r_ij).
  std::vector<double> potentials() const {
    std::vector<double> pi(std::size_t(2 * n_));
    for (int i = 0; i < n_; ++i) pi[std::size_t(i)] = -u_[std::size_t(i)];
    for (int j = 0; j < n_; ++j) pi[std::size_t(n_ + j)] = v_[std::size_t(j)];
    return pi;
  }

  const std::vector<int>& assignment() const { return col4row_; }

 private:
  // min over row i's arcs of C_ij - v_j.
  double row_minimum(int i) const {
    double best = std::numeric_limits<double>::infinity();
    for (std::int64_t a = off_[std::size_t(i)]; a < off_[std::size_t(i) + 1]; ++a)
      best = std::min(best, cost_[std::size_t(a)] - v_[std::size_t(col_[std::size_t(a)])]);
    return best;
  }

  void assign(int i, int j) {
    col4row_[std::size_t(i)] = j;
    row4col_[std::size_t(j)] = i;
  }

  bool augment(int start) {
    using Entry = std::pair<double, int>;  // (distance, column), a min-heap with stale entries
    std::vector<Entry>& heap = heap_;
    heap.clear();
    touched_.clear();
    rows_seen_.clear();
    double min_val = 0;
    int i = start, sink = -1;
    while (sink < 0) {
      rows_seen_.push_back(i);
      const double base = min_val - u_[std::size_t(i)];
      for (std::int64_t a = off_[std::size_t(i)]; a < off_[std::size_t(i) + 1]; ++a) {
        const int j = col_[std::size_t(a)];
        if (scanned_[std::size_t(j)]) continue;
        const double r = base + cost_[std::size_t(a)] - v_[std::size_t(j)];
        if (r < dist_[std::size_t(j)]) {
          if (!std::isfinite(dist_[std::size_t(j)])) touched_.push_back(j);
          dist_[std::size_t(j)] = r;
          pred_[std::size_t(j)] = i;
          heap.emplace_back(r, j);
          std::push_heap(heap.begin(), heap.end(), std::greater<Entry>());
        }
      }
      int j = -1;
      while (!heap.empty()) {
        std::pop_heap(heap.begin(), heap.end(), std::greater<Entry>());
        const Entry e = heap.back();
        heap.pop_back();
        if (!scanned_[std::size_t(e.second)] && e.first == dist_[std::size_t(e.second)]) {
          j = e.second;
          break;
        }
      }
      if (j < 0) {
        reset();
        return false;
      }
      min_val = dist_[std::size_t(j)];
      scanned_[std::size_t(j)] = 1;
      if (row4col_[std::size_t(j)] < 0)
        sink = j;
      else
        i = row4col_[std::size_t(j)];
    }
    // Duals: the start row gains the path length; every other row and column reached before
    // the sink moves by how much sooner it was reached.
    u_[std::size_t(start)] += min_val;
    for (int r : rows_seen_) {
      if (r != start) u_[std::size_t(r)] += min_val - dist_[std::size_t(col4row_[std::size_t(r)])];
    }
    for (int j : touched_) {
      if (scanned_[std::size_t(j)]) v_[std::size_t(j)] -= min_val - dist_[std::size_t(j)];
    }
    // Flip the path: each column on it takes the row that reached it.
    for (int j = sink;;) {
      const int r = pred_[std::size_t(j)];
      row4col_[std::size_t(j)] = r;
      std::swap(col4row_[std::size_t(r)], j);
      if (r == start) break;
    }
    reset();
    return true;
  }

  void reset() {
    for (int j : touched_) {
      dist_[std::size_t(j)] = std::numeric_limits<double>::infinity();
      scanned_[std::size_t(j)] = 0;
    }
  }

  const Eigen::Ref<const RowMatrixXd>& C_;
  const std::vector<std::vector<int>>& rows_;  // the arc set, grown by the caller between rounds
  int n_;
  std::vector<std::int64_t> off_;  // the arc set as CSR: row i's arcs are [off_[i], off_[i + 1])
  std::vector<int> col_;
  std::vector<double> cost_;
  std::vector<double> u_, v_;
  std::vector<int> col4row_, row4col_;
  std::vector<double> dist_;  // per column, this augmentation; +inf when untouched
  std::vector<int> pred_;     // per column: the row it was reached from
  std::vector<char> scanned_;
  std::vector<int> touched_, rows_seen_;
  std::vector<std::pair<double, int>> heap_;
};

// The square problem by column generation over SparseAssignment; `rows` is the initial arc set.
// Returns the assignment (col4row) and counts the rounds.
std::vector<int> solve_assignment(const Eigen::Ref<const RowMatrixXd>& C,
                                  std::vector<std::vector<int>>& rows, double tolerance,
                                  int per_row, int& rounds) {
  const int n = int(C.rows());
  SparseAssignment solver(C, rows);
  while (true) {
    if (!solver.augment_free_rows()) {
      throw std::runtime_error("optimal_transport: the arc set of a " + std::to_string(n) + " by " +
                               std::to_string(n) + " assignment has no perfect matching");
    }
    ++rounds;
    std::vector<std::size_t> before(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) before[i] = rows[i].size();
    if (!price(C, solver.potentials(), tolerance, per_row, rows)) break;
    solver.rebuild();
    for (int i = 0; i < n; ++i) {
      if (rows[std::size_t(i)].size() != before[std::size_t(i)]) solver.reopen(i);
    }
  }
  return solver.assignment();
}

}  // namespace

OptimalTransport optimal_transport(const Eigen::Ref<const RowMatrixXd>& C,
                                   const OptimalTransportOptions& options) {
  const std::int64_t n = C.rows(), m = C.cols();
  if (n == 0 || m == 0) {
    throw InputError("optimal_transport: cost matrix is " + std::to_string(n) + " by " +
                     std::to_string(m) + " (expected at least one row and one column)");
  }
  if (!C.allFinite()) {
    for (std::int64_t i = 0; i < n; ++i) {
      for (std::int64_t j = 0; j < m; ++j) {
        if (!std::isfinite(C(i, j))) {
          throw InputError("optimal_transport: non-finite cost C(" + std::to_string(i) + ", " +
                           std::to_string(j) + ")");
        }
      }
    }
  }
  const double max_abs = C.cwiseAbs().maxCoeff();
  if (options.candidates < 0 || options.assignment_candidates < 0 || options.added_per_source < 1 ||
      !(options.pricing_tolerance >= 0)) {
    throw InputError(
        "OptimalTransportOptions: candidates and assignment_candidates must be >= 0, "
        "added_per_source >= 1 and pricing_tolerance >= 0");
  }
  // Integer masses: each source sends m/g units, each sink receives n/g; total n m / g.
  const std::int64_t g = std::gcd(n, m);
  const std::int64_t supply = m / g, demand = n / g, total = n * (m / g);
  constexpr std::int64_t kMax = std::numeric_limits<int>::max();
  if (n + m > kMax || n * m > kMax || total > kMax) {
    throw InputError("optimal_transport: a " + std::to_string(n) + " by " + std::to_string(m) +
                     " problem exceeds the 32-bit flow and arc counts");
  }

  OptimalTransport out;
  out.source_supply = supply;
  out.sink_demand = demand;
  FlowSolution flow;
  const int k = options.candidates;
  const double tolerance = options.pricing_tolerance * max_abs;
  if (n == m && options.solver == OtSolver::kAuto) {
    // An assignment: start from the candidate arcs (every arc for small problems).
    const int ka = options.assignment_candidates;
    std::vector<std::vector<int>> rows;
    if (ka == 0 || n <= 2 * std::int64_t(ka)) {
      rows.assign(std::size_t(n), std::vector<int>(std::size_t(n)));
      for (auto& r : rows) std::iota(r.begin(), r.end(), 0);
    } else {
      rows = initial_arcs(C, ka, 1, 1);
    }
    const std::vector<int> col4row =
        solve_assignment(C, rows, tolerance, options.added_per_source, out.rounds);
    for (const auto& r : rows) out.arcs += std::int64_t(r.size());
    for (int i = 0; i < int(n); ++i) flow.flows.push_back({{i, col4row[std::size_t(i)]}, 1});
  } else if (k == 0 || std::min(n, m) <= 2 * std::int64_t(k)) {
    flow = solve_flow(C, nullptr, int(supply), int(demand), options);
    out.rounds = 1;
    out.arcs = n * m;
  } else {
    std::vector<std::vector<int>> rows = initial_arcs(C, k, int(supply), int(demand));
    while (true) {
      const ArcSet arcs = pack(rows);
      flow = solve_flow(C, &arcs, int(supply), int(demand), options);
      ++out.rounds;
      out.arcs = std::int64_t(arcs.sinks.size());
      if (!price(C, flow.pi, tolerance, options.added_per_source, rows)) break;
    }
  }

  const double inv_total = 1.0 / double(total);
  if (options.want_plan && n == m) out.assignment.assign(std::size_t(n), -1);
  double c = 0;
  std::sort(flow.flows.begin(), flow.flows.end());
  for (const auto& [ij, f] : flow.flows) {
    c += double(f) * C(ij.first, ij.second);
    if (options.want_plan) {
      out.plan.push_back({Index(ij.first), Index(ij.second), double(f) * inv_total});
      if (n == m) out.assignment[std::size_t(ij.first)] = Index(ij.second);
    }
  }
  out.cost = c * inv_total;
  return out;
}

}  // namespace arapd::geometry
