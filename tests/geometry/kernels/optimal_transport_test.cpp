// Tests of optimal_transport: brute force over permutations (n = m <= 7) and over the vertices
// of the transport polytope (2 x 3), scaling invariance, zero-diagonal costs, column generation
// against the complete graph, and input errors.
#include "geometry/kernels/optimal_transport.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

RowMatrixXd random_costs(int n, int m, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  RowMatrixXd C(n, m);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) C(i, j) = u(rng);
  }
  return C;
}

// Row sums 1/n, column sums 1/m, non-negative masses, and cost = sum P_ij C_ij.
void expect_valid_plan(const OptimalTransport& ot, const RowMatrixXd& C) {
  const int n = int(C.rows()), m = int(C.cols());
  std::vector<double> rows(n, 0.0), cols(m, 0.0);
  double cost = 0;
  for (const TransportEntry& e : ot.plan) {
    ASSERT_GE(e.i, 0);
    ASSERT_LT(e.i, n);
    ASSERT_GE(e.j, 0);
    ASSERT_LT(e.j, m);
    EXPECT_GT(e.mass, 0.0);
    rows[e.i] += e.mass;
    cols[e.j] += e.mass;
    cost += e.mass * C(e.i, e.j);
  }
  for (double r : rows) EXPECT_NEAR(r, 1.0 / n, 1e-15);
  for (double c : cols) EXPECT_NEAR(c, 1.0 / m, 1e-15);
  EXPECT_NEAR(cost, ot.cost, 1e-14);
  EXPECT_LE(ot.plan.size(), std::size_t(n + m - 1));  // a basic solution
}

TEST(OptimalTransport, MatchesBruteForceOverPermutations) {
  std::mt19937_64 rng(1);
  for (int n = 1; n <= 7; ++n) {
    for (int trial = 0; trial < 5; ++trial) {
      const RowMatrixXd C = random_costs(n, n, rng);
      std::vector<int> perm(n);
      std::iota(perm.begin(), perm.end(), 0);
      double best = std::numeric_limits<double>::infinity();
      do {
        double c = 0;
        for (int i = 0; i < n; ++i) c += C(i, perm[i]);
        best = std::min(best, c / n);
      } while (std::next_permutation(perm.begin(), perm.end()));
      const OptimalTransport ot = optimal_transport(C);
      EXPECT_NEAR(ot.cost, best, 1e-12) << "n = " << n;
      ASSERT_EQ(ot.assignment.size(), std::size_t(n));
      double from_assignment = 0;
      std::vector<int> seen(n, 0);
      for (int i = 0; i < n; ++i) {
        from_assignment += C(i, ot.assignment[i]);
        ++seen[ot.assignment[i]];
      }
      EXPECT_NEAR(from_assignment / n, best, 1e-12);
      for (int s : seen) EXPECT_EQ(s, 1);  // a permutation
      expect_valid_plan(ot, C);
    }
  }
}

// Minimum of sum P_ij C_ij over the 2 x 3 transport polytope (rows 1/2, columns 1/3), without an
// LP solver: the plans form a two-parameter family P_00 = a, P_01 = b (the rest follows from the
// marginals), the optimum of a linear cost is attained at a vertex, and at a vertex at least two
// of the six entries vanish; so enumerate every pair of entries set to zero.
double brute_force_2x3(const RowMatrixXd& C) {
  double best = std::numeric_limits<double>::infinity();
  auto cost = [&](double a, double b) {
    const double p[2][3] = {{a, b, 0.5 - a - b}, {1.0 / 3 - a, 1.0 / 3 - b, a + b - 1.0 / 6}};
    double c = 0;
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 3; ++j) {
        if (p[i][j] < -1e-15) return std::numeric_limits<double>::infinity();
        c += p[i][j] * C(i, j);
      }
    }
    return c;
  };
  // Each entry is affine in (a, b); the vertices are the feasible intersections of two of the
  // lines {entry = 0}.
  const double lines[6][3] = {
      // alpha a + beta b + gamma = entry
      {1, 0, 0}, {0, 1, 0}, {-1, -1, 0.5}, {-1, 0, 1. / 3}, {0, -1, 1. / 3}, {1, 1, -1. / 6}};
  for (int p = 0; p < 6; ++p) {
    for (int q = p + 1; q < 6; ++q) {
      const double det = lines[p][0] * lines[q][1] - lines[p][1] * lines[q][0];
      if (std::abs(det) < 1e-12) continue;
      const double a = (-lines[p][2] * lines[q][1] + lines[q][2] * lines[p][1]) / det;
      const double b = (-lines[p][0] * lines[q][2] + lines[q][0] * lines[p][2]) / det;
      best = std::min(best, cost(a, b));
    }
  }
  return best;
}

TEST(OptimalTransport, TwoByThreeMatchesPolytopeVertices) {
  std::mt19937_64 rng(2);
  for (int trial = 0; trial < 50; ++trial) {
    const RowMatrixXd C = random_costs(2, 3, rng);
    const OptimalTransport ot = optimal_transport(C);
    EXPECT_NEAR(ot.cost, brute_force_2x3(C), 1e-12);
    EXPECT_EQ(ot.source_supply, 3);
    EXPECT_EQ(ot.sink_demand, 2);
    EXPECT_TRUE(ot.assignment.empty());
    expect_valid_plan(ot, C);
    // Transposing swaps the roles and keeps the optimum.
    const RowMatrixXd Ct = C.transpose();
    EXPECT_NEAR(optimal_transport(Ct).cost, ot.cost, 1e-12);
  }
}

TEST(OptimalTransport, UnequalSizesUseGcdScaledSupplies) {
  std::mt19937_64 rng(3);
  const RowMatrixXd C = random_costs(4, 6, rng);  // gcd 2: supply 3, demand 2
  const OptimalTransport ot = optimal_transport(C);
  EXPECT_EQ(ot.source_supply, 3);
  EXPECT_EQ(ot.sink_demand, 2);
  expect_valid_plan(ot, C);
  // One source: everything goes out of it, so the cost is the mean of its row.
  const RowMatrixXd row = random_costs(1, 5, rng);
  EXPECT_NEAR(optimal_transport(row).cost, row.mean(), 1e-15);
}

TEST(OptimalTransport, ScalingAndShiftInvariance) {
  std::mt19937_64 rng(4);
  const RowMatrixXd C = random_costs(9, 6, rng);
  const double base = optimal_transport(C).cost;
  for (double s : {1e-6, 3.0, 1e6}) {
    EXPECT_NEAR(optimal_transport(RowMatrixXd(s * C)).cost, s * base, 1e-12 * s) << s;
  }
  // Adding a constant to every cost adds it to the optimum (sum P = 1).
  EXPECT_NEAR(optimal_transport(RowMatrixXd(C.array() - 5.0)).cost, base - 5.0, 1e-12);
}

TEST(OptimalTransport, ZeroDiagonalGivesZero) {
  std::mt19937_64 rng(5);
  for (int n : {1, 7, 60}) {
    RowMatrixXd C = random_costs(n, n, rng).array() + 0.1;
    C.diagonal().setZero();
    const OptimalTransport ot = optimal_transport(C);
    EXPECT_EQ(ot.cost, 0.0);
    for (int i = 0; i < n; ++i) EXPECT_EQ(ot.assignment[i], i);
  }
}

TEST(OptimalTransport, ColumnGenerationMatchesCompleteGraph) {
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g;
  for (const auto& [n, m] : std::vector<std::pair<int, int>>{{300, 300}, {257, 190}, {120, 400}}) {
    // Squared distances between two point clouds (geometric costs, the d_W use) and random ones.
    MatrixX3d x(n, 3), y(m, 3);
    for (int i = 0; i < n; ++i) x.row(i) << g(rng), g(rng), g(rng);
    for (int j = 0; j < m; ++j) y.row(j) << g(rng) + 0.3, g(rng), g(rng);
    RowMatrixXd geo(n, m);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) geo(i, j) = (x.row(i) - y.row(j)).squaredNorm();
    }
    for (const RowMatrixXd& C : {geo, random_costs(n, m, rng)}) {
      OptimalTransportOptions dense;
      dense.candidates = 0;
      dense.solver = OtSolver::kNetworkSimplex;
      const OptimalTransport full = optimal_transport(C, dense);
      OptimalTransportOptions sparse;
      sparse.candidates = 5;
      sparse.solver = OtSolver::kNetworkSimplex;
      const OptimalTransport cg = optimal_transport(C, sparse);
      EXPECT_EQ(full.rounds, 1);
      EXPECT_GE(cg.rounds, 1);
      EXPECT_LT(cg.arcs, std::int64_t(n) * m);
      EXPECT_NEAR(cg.cost, full.cost, 1e-12 * std::max(1.0, full.cost)) << n << " x " << m;
      expect_valid_plan(cg, C);
    }
  }
}

// The square case's shortest-augmenting-path solver (the default for n = m) against LEMON's
// network simplex on the complete graph: geometric, random, tied integer and constant costs,
// sizes from 1 up; from every arc, from the default candidates, and from 2 candidates per row
// and column (many pricing rounds, rows re-opened and re-augmented).
TEST(OptimalTransport, AssignmentSolverMatchesNetworkSimplex) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g;
  std::uniform_int_distribution<int> small(0, 2);
  for (const int n : {1, 2, 3, 17, 97, 301}) {
    MatrixX3d x(n, 3), y(n, 3);
    for (int i = 0; i < n; ++i) x.row(i) << g(rng), g(rng), g(rng);
    for (int i = 0; i < n; ++i) y.row(i) << g(rng) + 0.3, g(rng), g(rng);
    RowMatrixXd geo(n, n), ties(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        geo(i, j) = (x.row(i) - y.row(j)).squaredNorm();
        ties(i, j) = small(rng);
      }
    }
    const RowMatrixXd constant = RowMatrixXd::Constant(n, n, 0.7);
    const std::vector<RowMatrixXd> costs = {geo, random_costs(n, n, rng), ties, constant};
    for (std::size_t c = 0; c < costs.size(); ++c) {
      const RowMatrixXd& C = costs[c];
      OptimalTransportOptions lemon;
      lemon.candidates = 0;
      lemon.solver = OtSolver::kNetworkSimplex;
      const double reference = optimal_transport(C, lemon).cost;
      for (const int candidates : {0, 48, 2}) {
        SCOPED_TRACE("n " + std::to_string(n) + ", candidates " + std::to_string(candidates));
        OptimalTransportOptions o;
        o.assignment_candidates = candidates;
        const OptimalTransport ot = optimal_transport(C, o);
        EXPECT_NEAR(ot.cost, reference, 1e-12 * std::max(1.0, reference));
        expect_valid_plan(ot, C);
        ASSERT_EQ(ot.assignment.size(), std::size_t(n));
        std::vector<bool> used(n, false);
        for (const Index j : ot.assignment) {
          ASSERT_GE(j, 0);
          ASSERT_LT(j, n);
          EXPECT_FALSE(used[j]);
          used[j] = true;
        }
        // Geometric costs from 2 candidates: the first sparse optimum is not the full one.
        if (candidates == 2 && n >= 97 && c == 0) EXPECT_GT(ot.rounds, 1);
      }
    }
  }
}

TEST(OptimalTransport, CostOnlyLeavesPlanEmpty) {
  std::mt19937_64 rng(7);
  const RowMatrixXd C = random_costs(5, 5, rng);
  OptimalTransportOptions o;
  o.want_plan = false;
  const OptimalTransport ot = optimal_transport(C, o);
  EXPECT_TRUE(ot.plan.empty());
  EXPECT_TRUE(ot.assignment.empty());
  EXPECT_NEAR(ot.cost, optimal_transport(C).cost, 1e-15);
}

TEST(OptimalTransport, AllPivotRulesAgree) {
  std::mt19937_64 rng(8);
  const RowMatrixXd C = random_costs(30, 45, rng);
  const double base = optimal_transport(C).cost;
  for (OtPivotRule r : {OtPivotRule::kFirstEligible, OtPivotRule::kBestEligible,
                        OtPivotRule::kCandidateList, OtPivotRule::kAlteringList}) {
    OptimalTransportOptions o;
    o.pivot = r;
    EXPECT_NEAR(optimal_transport(C, o).cost, base, 1e-12);
  }
}

TEST(OptimalTransport, BadInputThrows) {
  EXPECT_THROW(optimal_transport(RowMatrixXd(0, 3)), InputError);
  EXPECT_THROW(optimal_transport(RowMatrixXd(2, 0)), InputError);
  RowMatrixXd C = RowMatrixXd::Ones(3, 3);
  C(1, 2) = std::nan("");
  EXPECT_THROW(optimal_transport(C), InputError);
  C(1, 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(optimal_transport(C), InputError);
  OptimalTransportOptions o;
  o.candidates = -1;
  EXPECT_THROW(optimal_transport(RowMatrixXd::Ones(2, 2), o), InputError);
  o.candidates = 12;
  o.assignment_candidates = -1;
  EXPECT_THROW(optimal_transport(RowMatrixXd::Ones(2, 2), o), InputError);
}

}  // namespace
}  // namespace arapd::geometry
