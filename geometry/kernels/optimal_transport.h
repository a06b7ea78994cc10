#pragma once
// Exact optimal transport between two uniform empirical distributions, by LEMON's network
// simplex (DESIGN.md section 5, d_W: "exact OT; LEMON's network simplex is the same algorithm POT
// uses"). The d_W of the paper's "Experimental Setup" is optimal_transport(C).cost with C the
// Chamfer cost matrix between generated and training shapes (chamfer_hausdorff.h).
//
// Problem: n sources with mass 1/n each, m sinks with mass 1/m each, cost C_ij (row-major n by m,
// any finite doubles, in the units of the ground metric). Find the plan P >= 0 (n by m) with row
// sums 1/n and column sums 1/m minimising cost = sum_ij P_ij C_ij.
//
// Method: the equivalent integer min-cost flow on the bipartite graph, with supply m/g at every
// source and demand n/g at every sink (g = gcd(n, m); LEMON needs integer supplies), costs kept
// in double; P_ij = flow_ij / (n m / g). LEMON's simplex keeps a strongly feasible spanning tree,
// so it cannot cycle and terminates with an optimal basic solution (it has no iteration cap). A
// basic solution has at most n + m - 1 non-zero entries; for n = m every supply is 1 and the
// optimal plan is a permutation (an assignment).
//
// Large problems are solved by column generation (delayed arc pricing) instead of on all n m
// arcs: solve on a sparse arc set (the `candidates` cheapest sinks of every source and sources
// of every sink, plus a north-west-corner plan so the subproblem is feasible), take LEMON's dual
// potentials pi, add the arcs whose reduced cost C_ij + pi_i - pi_j is negative, and repeat.
// When no arc prices out, the duals are feasible for the complete problem, so the sparse optimum
// is the exact optimum of the full LP (weak duality), to within `pricing_tolerance`.
//
// Square problems (n = m, the d_W protocol's 2000 x 2000) are assignment problems, and by default
// their subproblems are solved by shortest augmenting paths instead (Jonker & Volgenant 1987:
// column reduction, augmenting row reduction, then Dijkstra over the sparse arcs with a binary
// heap and the dual updates of Crouse 2016, "On implementing 2D rectangular assignment
// algorithms", as in scipy's linear_sum_assignment). That solver keeps its duals and assignment
// across pricing rounds: a row that gains an arc pricing out lowers its dual to its new minimum
// reduced cost (every arc's reduced cost stays >= 0) and, if its assigned arc is then no longer
// tight, is freed and re-augmented; LEMON re-solves every round from scratch. Same stopping rule,
// same exactness: no arc of the complete problem prices out, and every assigned arc is tight.
// It starts from more candidates (`assignment_candidates`, 48: two rounds at 2000 x 2000 against
// seven with 12) because its cost is the rounds' re-augmentations (docs/benchmarks.md).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

// LEMON's pivot rules (lemon::NetworkSimplex::PivotRule).
enum class OtPivotRule {
  kBlockSearch,    // LEMON's default and the fastest in its tests (POT uses it too)
  kFirstEligible,  // first arc with negative reduced cost
  kBestEligible,   // arc with the most negative reduced cost (slow, a full scan per pivot)
  kCandidateList,  // candidate list of arcs refreshed periodically
  kAlteringList,   // altering candidate list
};

// Which exact solver the subproblems use.
enum class OtSolver {
  kAuto,            // shortest augmenting paths for n = m (an assignment), else network simplex
  kNetworkSimplex,  // LEMON's network simplex always
};

struct OptimalTransportOptions {
  OtSolver solver = OtSolver::kAuto;
  // Pivot rule of the network simplex.
  OtPivotRule pivot = OtPivotRule::kBlockSearch;
  // Let LEMON store the arcs in a mixed order (its default; more robust block search).
  bool arc_mixing = true;
  // Fill OptimalTransport::plan (and assignment when n = m); false returns the cost only.
  bool want_plan = true;
  // Column generation: initial arcs per source and per sink (the cheapest ones). 0, or
  // min(n, m) <= 2 * candidates, solves on the complete graph in one go.
  int candidates = 12;
  // The same for the square (assignment) solver; 0, or n <= 2 * assignment_candidates, starts
  // from every arc.
  int assignment_candidates = 48;
  // Column generation: an arc prices out when C_ij + pi_i - pi_j < -pricing_tolerance * max|C|.
  double pricing_tolerance = 1e-12;
  // Column generation: most arcs added per source in one pricing round (the most negative).
  int added_per_source = 8;
};

// One non-zero entry of the transport plan.
struct TransportEntry {
  Index i = 0;      // source (row of C), in [0, n)
  Index j = 0;      // sink (column of C), in [0, m)
  double mass = 0;  // P_ij, in (0, 1]; all masses sum to 1
};

struct OptimalTransport {
  double cost = 0;                   // sum_ij P_ij C_ij, units of C
  std::vector<TransportEntry> plan;  // non-zero P_ij sorted by (i, j); at most n + m - 1
  std::vector<Index> assignment;     // n = m only: P_{i, assignment[i]} = 1/n; else empty
  std::int64_t source_supply = 0;    // integer supply of each source in the flow (m / g)
  std::int64_t sink_demand = 0;      // integer demand of each sink in the flow (n / g)
  int rounds = 0;                    // subproblem solves (1 on the complete graph)
  std::int64_t arcs = 0;             // arcs of the last (largest) solve
};

// Optimal transport between uniform distributions on the rows and the columns of C.
// C: n by m costs (n, m >= 1), finite. Throws InputError on an empty or non-finite C or when
// n m / gcd(n, m) overflows the 32-bit flow type; throws std::runtime_error if LEMON reports the
// (balanced, uncapacitated, hence always feasible and bounded) problem infeasible or unbounded.
OptimalTransport optimal_transport(const Eigen::Ref<const RowMatrixXd>& C,
                                   const OptimalTransportOptions& options = {});

}  // namespace arapd::geometry
