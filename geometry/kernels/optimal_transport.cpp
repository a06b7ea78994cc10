#include "geometry/kernels/optimal_transport.h"

#include <algorithm>
#include <cmath>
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
  if (options.candidates < 0 || options.added_per_source < 1 || !(options.pricing_tolerance >= 0)) {
    throw InputError(
        "OptimalTransportOptions: candidates must be >= 0, added_per_source >= 1 and "
        "pricing_tolerance >= 0");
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
  if (k == 0 || std::min(n, m) <= 2 * std::int64_t(k)) {
    flow = solve_flow(C, nullptr, int(supply), int(demand), options);
    out.rounds = 1;
    out.arcs = n * m;
  } else {
    std::vector<std::vector<int>> rows = initial_arcs(C, k, int(supply), int(demand));
    const double tolerance = options.pricing_tolerance * max_abs;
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
