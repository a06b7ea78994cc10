// Tests of marching_cubes and its case table: watertight, welded, outward-oriented surfaces whose
// area, volume and topology match the analytic shapes, exact-iso robustness, box placement,
// identical output for any thread count, and agreement with a slow per-cube reference. Suites
// are named after the unit (snake_case), so `ctest -R marching` selects them.
#include <gtest/gtest.h>

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/core/error.h"
#include "geometry/core/simd_level.h"
#include "geometry/kernels/marching_cubes.h"
#include "geometry/kernels/marching_cubes_table.h"
#include "geometry/mesh/enclosed_volume.h"
#include "geometry/mesh/genus.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/non_manifold_edges.h"
#include "geometry/mesh/surface_area.h"
#include "geometry/mesh/surface_topology.h"

namespace arapd::geometry {
namespace {

using Field = std::function<double(const Eigen::RowVector3d&)>;

// Samples `f` at every sample position of an n^3 grid (or nx x ny x nz) spanning [lo, hi]^3.
ScalarGrid sample(const Field& f, Index nx, Index ny, Index nz, double lo = -1, double hi = 1) {
  ScalarGrid g(nx, ny, nz,
               grid_box_from_corners(Eigen::RowVector3d::Constant(lo),
                                     Eigen::RowVector3d::Constant(hi), nx, ny, nz));
  for (Index i = 0; i < nx; ++i) {
    for (Index j = 0; j < ny; ++j) {
      for (Index k = 0; k < nz; ++k) g.at(i, j, k) = static_cast<float>(f(g.position(i, j, k)));
    }
  }
  return g;
}

Field sphere_sdf(const Eigen::RowVector3d& c, double r) {
  return [c, r](const Eigen::RowVector3d& p) {
    return (p - c).norm() - r;
  };
}

// Torus around the z axis: major radius R, minor radius r.
Field torus_sdf(double R, double r) {
  return [R, r](const Eigen::RowVector3d& p) {
    const double q = std::hypot(p[0], p[1]) - R;
    return std::hypot(q, p[2]) - r;
  };
}

// Uniform noise in [-1, 1] with the boundary layer set outside (+1), so the surface is closed.
ScalarGrid noise_grid(Index nx, Index ny, Index nz, std::uint64_t seed, bool integer_values) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::uniform_int_distribution<int> n(-1, 1);
  ScalarGrid g(nx, ny, nz);
  for (Index i = 0; i < nx; ++i) {
    for (Index j = 0; j < ny; ++j) {
      for (Index k = 0; k < nz; ++k) {
        const bool boundary =
            i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1;
        g.at(i, j, k) = boundary ? 1.0f : (integer_values ? static_cast<float>(n(rng)) : u(rng));
      }
    }
  }
  return g;
}

// Each directed edge appears at most once and each undirected edge exactly twice: a closed,
// consistently oriented, edge-manifold surface.
void expect_closed_oriented(const TriMesh& m) {
  EXPECT_EQ(non_manifold_edges(m.F).edges.rows(), 0);
  std::set<std::pair<Index, Index>> directed;
  for (Index f = 0; f < m.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const bool fresh = directed.insert({m.F(f, c), m.F(f, (c + 1) % 3)}).second;
      EXPECT_TRUE(fresh) << "directed edge " << m.F(f, c) << " -> " << m.F(f, (c + 1) % 3)
                         << " appears twice";
    }
  }
  const SurfaceTopology t = surface_topology(m.F);
  for (const ComponentTopology& c : t.per_component) {
    EXPECT_TRUE(c.is_closed_oriented_manifold());
    EXPECT_EQ(c.num_non_manifold_vertices, 0);
  }
}

void expect_finite(const TriMesh& m) {
  EXPECT_TRUE(m.V.allFinite());
  for (Index f = 0; f < m.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_GE(m.F(f, c), 0);
      ASSERT_LT(m.F(f, c), m.V.rows());
    }
  }
}

// Every vertex is referenced by a triangle.
void expect_all_vertices_used(const TriMesh& m) {
  std::vector<bool> used(m.V.rows(), false);
  for (Index f = 0; f < m.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) used[m.F(f, c)] = true;
  }
  EXPECT_EQ(std::count(used.begin(), used.end(), false), 0);
}

Index num_distinct_positions(const MatrixX3d& V) {
  std::set<std::array<double, 3>> s;
  for (Index v = 0; v < V.rows(); ++v) s.insert({V(v, 0), V(v, 1), V(v, 2)});
  return static_cast<Index>(s.size());
}

// Slow per-cube reference of the documented output: vertices keyed by
// ((i * ny + j) * 3 + axis) * nz + k, triangles in cube order, same case table.
TriMesh reference_marching_cubes(const ScalarGridView& g, float iso) {
  TriMesh m;
  m.V.resize(0, 3);
  m.F.resize(0, 3);
  if (g.nx < 2 || g.ny < 2 || g.nz < 2) return m;
  const Index n[3] = {g.nx, g.ny, g.nz};
  auto inside = [&](Index i, Index j, Index k) {
    return g.at(i, j, k) < iso;
  };
  std::map<std::int64_t, Index> vertex_of_key;
  std::vector<Eigen::RowVector3d> positions;
  for (Index i = 0; i < g.nx; ++i) {
    for (Index j = 0; j < g.ny; ++j) {
      for (int a = 0; a < 3; ++a) {
        for (Index k = 0; k < g.nz; ++k) {
          Index q[3] = {i, j, k};
          if (q[a] + 1 >= n[a]) continue;
          Index p[3] = {i, j, k};
          ++p[a];
          if (inside(i, j, k) == inside(p[0], p[1], p[2])) continue;
          const double v0 = g.at(i, j, k), v1 = g.at(p[0], p[1], p[2]);
          const double t = (static_cast<double>(iso) - v0) / (v1 - v0);
          double x[3] = {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)};
          x[a] += t;
          Eigen::RowVector3d pos;
          for (int b = 0; b < 3; ++b) pos[b] = g.box.origin[b] + g.box.spacing[b] * x[b];
          vertex_of_key[((static_cast<std::int64_t>(i) * g.ny + j) * 3 + a) * g.nz + k] =
              static_cast<Index>(positions.size());
          positions.push_back(pos);
        }
      }
    }
  }
  const MarchingCubesTable& table = marching_cubes_table();
  std::vector<std::array<Index, 3>> tris;
  for (Index i = 0; i + 1 < g.nx; ++i) {
    for (Index j = 0; j + 1 < g.ny; ++j) {
      for (Index k = 0; k + 1 < g.nz; ++k) {
        int code = 0;
        for (int c = 0; c < 8; ++c) {
          if (inside(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1))) code |= 1 << c;
        }
        for (int t = 0; t < table.num_triangles[code]; ++t) {
          std::array<Index, 3> tri;
          for (int c = 0; c < 3; ++c) {
            const int e = table.triangles[code][3 * t + c];
            const int corner = kCubeEdgeCorner[e][0];
            const Index pi = i + (corner & 1), pj = j + ((corner >> 1) & 1),
                        pk = k + ((corner >> 2) & 1);
            const std::int64_t key =
                ((static_cast<std::int64_t>(pi) * g.ny + pj) * 3 + cube_edge_axis(e)) * g.nz + pk;
            tri[c] = vertex_of_key.at(key);
          }
          tris.push_back(tri);
        }
      }
    }
  }
  m.V.resize(static_cast<Eigen::Index>(positions.size()), 3);
  for (std::size_t v = 0; v < positions.size(); ++v) m.V.row(v) = positions[v];
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f) m.F.row(f) << tris[f][0], tris[f][1], tris[f][2];
  return m;
}

void expect_identical(const TriMesh& a, const TriMesh& b) {
  ASSERT_EQ(a.V.rows(), b.V.rows());
  ASSERT_EQ(a.F.rows(), b.F.rows());
  EXPECT_TRUE(a.V == b.V);
  EXPECT_TRUE(a.F == b.F);
}

// Number of 6-connected components of the inside samples.
int inside_components_6(const ScalarGrid& g, float iso) {
  std::vector<int> label(g.values.size(), -1);
  int count = 0;
  for (Index i = 0; i < g.nx; ++i) {
    for (Index j = 0; j < g.ny; ++j) {
      for (Index k = 0; k < g.nz; ++k) {
        if (!(g.at(i, j, k) < iso) || label[g.view().linear_index(i, j, k)] >= 0) continue;
        std::vector<std::array<Index, 3>> stack{{i, j, k}};
        label[g.view().linear_index(i, j, k)] = count;
        while (!stack.empty()) {
          const auto p = stack.back();
          stack.pop_back();
          for (int a = 0; a < 3; ++a) {
            for (int s : {-1, 1}) {
              auto q = p;
              q[a] += s;
              if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= g.nx || q[1] >= g.ny ||
                  q[2] >= g.nz) {
                continue;
              }
              const std::int64_t x = g.view().linear_index(q[0], q[1], q[2]);
              if (g.values[x] < iso && label[x] < 0) {
                label[x] = count;
                stack.push_back(q);
              }
            }
          }
        }
        ++count;
      }
    }
  }
  return count;
}

TEST(MarchingCubesTable, EveryCaseClosesInsideABoundaryLayer) {
  // Each of the 256 cases as the inner 2x2x2 block of a 4x4x4 grid whose boundary is outside:
  // the surface must be closed, oriented, one genus-0 sphere per 6-connected inside component.
  const MarchingCubesTable& table = marching_cubes_table();
  EXPECT_EQ(table.num_triangles[0], 0);
  EXPECT_EQ(table.num_triangles[255], 0);
  for (int code = 0; code < 256; ++code) {
    ScalarGrid g(4, 4, 4, {}, 1.0f);
    for (int c = 0; c < 8; ++c) {
      g.at(1 + (c & 1), 1 + ((c >> 1) & 1), 1 + ((c >> 2) & 1)) = (code >> c) & 1 ? -1.0f : 1.0f;
    }
    const TriMesh m = marching_cubes(g);
    SCOPED_TRACE("case " + std::to_string(code));
    if (code == 0) {
      EXPECT_EQ(m.F.rows(), 0);
      continue;
    }
    if (code != 255) {
      EXPECT_GT(table.num_triangles[code], 0);
    }
    expect_closed_oriented(m);
    const std::vector<Index> gs = genus(m.F);
    EXPECT_EQ(static_cast<int>(gs.size()), inside_components_6(g, 0.0f));
    for (Index x : gs) EXPECT_EQ(x, 0);
    EXPECT_GT(enclosed_volume(m.V, m.F), 0);
    expect_identical(m, reference_marching_cubes(g.view(), 0.0f));
  }
}

TEST(MarchingCubesTable, SingleCubeHasOneVertexPerCrossedEdgeAndOpenEdgesOnFaces) {
  // For every case of one cube, its triangles' boundary edges lie on the cube faces and each
  // crossed cube edge carries exactly one vertex.
  for (int code = 1; code < 255; ++code) {
    ScalarGrid g(2, 2, 2);
    for (int c = 0; c < 8; ++c) {
      g.at(c & 1, (c >> 1) & 1, (c >> 2) & 1) = (code >> c) & 1 ? -1.0f : 1.0f;
    }
    const TriMesh m = marching_cubes(g);
    int crossed = 0;
    for (int e = 0; e < kCubeEdges; ++e) {
      crossed += ((code >> kCubeEdgeCorner[e][0]) & 1) != ((code >> kCubeEdgeCorner[e][1]) & 1);
    }
    EXPECT_EQ(m.V.rows(), crossed) << "case " << code;
    expect_all_vertices_used(m);
    // Vertices sit at edge midpoints (values -1 and +1); boundary edges lie in a face plane.
    const NonManifoldEdges open = non_manifold_edges(m.F);
    for (Index b = 0; b < open.edges.rows(); ++b) {
      EXPECT_EQ(open.face_count[b], 1) << "case " << code;
      const Eigen::RowVector3d p = m.V.row(open.edges(b, 0)), q = m.V.row(open.edges(b, 1));
      bool on_face = false;
      for (int a = 0; a < 3; ++a) {
        on_face = on_face || (p[a] == q[a] && (p[a] == 0.0 || p[a] == 1.0));
      }
      EXPECT_TRUE(on_face) << "case " << code;
    }
  }
}

TEST(MarchingCubes, SphereIsOneClosedGenus0SurfaceWithAnalyticAreaAndVolume) {
  const double r = 0.7;
  const ScalarGrid g = sample(sphere_sdf(Eigen::RowVector3d::Zero(), r), 64, 64, 64);
  const TriMesh m = marching_cubes(g);
  expect_finite(m);
  expect_closed_oriented(m);
  expect_all_vertices_used(m);
  const Genus0Check check = genus0_check(m.F);
  EXPECT_TRUE(check.ok) << check.reason;
  EXPECT_EQ(check.num_components, 1);
  EXPECT_EQ(check.euler_characteristic, 2);
  EXPECT_EQ(genus(m.F), std::vector<Index>{0});
  EXPECT_NEAR(surface_area(m.V, m.F), 4 * M_PI * r * r, 0.01 * 4 * M_PI * r * r);
  const double volume = enclosed_volume(m.V, m.F);
  EXPECT_GT(volume, 0);  // outward orientation
  EXPECT_NEAR(volume, 4.0 / 3.0 * M_PI * r * r * r, 0.01 * 4.0 / 3.0 * M_PI * r * r * r);
  EXPECT_EQ(num_distinct_positions(m.V), m.V.rows());  // welded: no duplicate vertex
  // Vertices lie close to the sphere (linear interpolation of the SDF along grid edges).
  const double h = g.box.spacing[0];
  for (Index v = 0; v < m.V.rows(); ++v) EXPECT_NEAR(m.V.row(v).norm(), r, 0.05 * h);
  // Each triangle's normal points away from the centre (outward).
  for (Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::RowVector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    EXPECT_GT((b - a).cross(c - a).dot(a + b + c), 0);
  }
}

TEST(MarchingCubes, TorusHasGenus1AndAnalyticAreaAndVolume) {
  const double R = 0.55, r = 0.25;
  const ScalarGrid g = sample(torus_sdf(R, r), 80, 80, 80);
  const TriMesh m = marching_cubes(g);
  expect_closed_oriented(m);
  const Genus0Check check = genus0_check(m.F);
  EXPECT_FALSE(check.ok);
  EXPECT_EQ(check.failure, Genus0Failure::kWrongEulerCharacteristic);
  EXPECT_EQ(check.euler_characteristic, 0);
  EXPECT_EQ(genus(m.F), std::vector<Index>{1});
  const double area = 4 * M_PI * M_PI * R * r, volume = 2 * M_PI * M_PI * R * r * r;
  EXPECT_NEAR(surface_area(m.V, m.F), area, 0.01 * area);
  EXPECT_NEAR(enclosed_volume(m.V, m.F), volume, 0.015 * volume);
}

TEST(MarchingCubes, TwoSeparateSpheresGiveTwoComponents) {
  const Field a = sphere_sdf({-0.5, 0, 0}, 0.3), b = sphere_sdf({0.5, 0.1, 0}, 0.35);
  const ScalarGrid g =
      sample([&](const Eigen::RowVector3d& p) { return std::min(a(p), b(p)); }, 48, 40, 36);
  const TriMesh m = marching_cubes(g);
  expect_closed_oriented(m);
  EXPECT_EQ(genus(m.F), (std::vector<Index>{0, 0}));
  const Genus0Check check = genus0_check(m.F);
  EXPECT_EQ(check.failure, Genus0Failure::kMultipleComponents);
  EXPECT_EQ(check.num_components, 2);
  EXPECT_EQ(check.euler_characteristic, 4);
  const double v = 4.0 / 3.0 * M_PI * (std::pow(0.3, 3) + std::pow(0.35, 3));
  EXPECT_NEAR(enclosed_volume(m.V, m.F), v, 0.03 * v);
}

TEST(MarchingCubes, RandomNoiseIsWatertightAndOriented) {
  // Values random in [-1, 1]: ambiguous faces everywhere, the case that tears the classic table.
  const std::vector<std::array<Index, 3>> sizes = {{3, 3, 3},  {7, 13, 5},  {16, 16, 16},
                                                   {5, 30, 9}, {33, 6, 70}, {10, 10, 131}};
  std::uint64_t seed = 1;
  for (const auto& s : sizes) {
    for (int rep = 0; rep < 3; ++rep, ++seed) {
      SCOPED_TRACE(std::to_string(s[0]) + "x" + std::to_string(s[1]) + "x" + std::to_string(s[2]) +
                   " seed " + std::to_string(seed));
      const ScalarGrid g = noise_grid(s[0], s[1], s[2], seed, false);
      const TriMesh m = marching_cubes(g);
      expect_finite(m);
      expect_closed_oriented(m);
      expect_all_vertices_used(m);
      EXPECT_EQ(num_distinct_positions(m.V), m.V.rows());
      // One component per 6-connected inside component or per enclosed outside cavity.
      EXPECT_GE(static_cast<int>(genus(m.F).size()), inside_components_6(g, 0.0f));
      expect_identical(m, reference_marching_cubes(g.view(), 0.0f));
    }
  }
}

TEST(MarchingCubes, ExactIsoValuesCountAsOutsideAndStayWatertight) {
  // Integer values in {-1, 0, 1} with iso 0: a third of the samples sit exactly on the iso value.
  std::uint64_t seed = 100;
  for (const auto& s : std::vector<std::array<Index, 3>>{{6, 6, 6}, {7, 13, 5}, {20, 17, 23}}) {
    for (int rep = 0; rep < 3; ++rep, ++seed) {
      const ScalarGrid g = noise_grid(s[0], s[1], s[2], seed, true);
      const TriMesh m = marching_cubes(g);
      expect_finite(m);
      expect_closed_oriented(m);
      expect_identical(m, reference_marching_cubes(g.view(), 0.0f));
    }
  }
  // An integer-valued "sphere" i^2 + j^2 + k^2 - 16 with many samples exactly on iso 0.
  ScalarGrid g(11, 11, 11);
  for (Index i = 0; i < 11; ++i) {
    for (Index j = 0; j < 11; ++j) {
      for (Index k = 0; k < 11; ++k) {
        g.at(i, j, k) =
            static_cast<float>((i - 5) * (i - 5) + (j - 5) * (j - 5) + (k - 5) * (k - 5) - 16);
      }
    }
  }
  const TriMesh m = marching_cubes(g);
  expect_finite(m);
  expect_closed_oriented(m);
  EXPECT_TRUE(genus0_check(m.F).ok) << genus0_check(m.F).reason;
  EXPECT_GT(enclosed_volume(m.V, m.F), 0);
  // Same field with iso slightly above: no sample on iso, same topology.
  const TriMesh m2 = marching_cubes(g, 1e-3f);
  EXPECT_TRUE(genus0_check(m2.F).ok);
}

TEST(MarchingCubes, SampleOnIsoIsOutsideAndReceivesTheVertex) {
  // Centre -1, all others exactly 0 = iso: only the centre is inside; its six edges end at
  // samples on iso, so the octahedron's vertices are those samples (t = 1 or 0, no NaN).
  const GridBox box{Eigen::RowVector3d(1, 2, 3), Eigen::RowVector3d(0.5, 0.25, 2)};
  ScalarGrid g(3, 3, 3, box, 0.0f);
  g.at(1, 1, 1) = -1.0f;
  const TriMesh m = marching_cubes(g);
  ASSERT_EQ(m.V.rows(), 6);
  ASSERT_EQ(m.F.rows(), 8);
  expect_closed_oriented(m);
  EXPECT_TRUE(genus0_check(m.F).ok);
  // Documented order, by the lower end's row (i, j), then axis, then k: row (0, 1) holds the x
  // edge into the centre, row (1, 0) the y edge, row (1, 1) the x and y edges out of it and then
  // its two z edges (k = 0 and k = 1).
  const std::vector<std::array<Index, 3>> expected = {{0, 1, 1}, {1, 0, 1}, {2, 1, 1},
                                                      {1, 2, 1}, {1, 1, 0}, {1, 1, 2}};
  for (Index v = 0; v < 6; ++v) {
    const auto& p = expected[v];
    EXPECT_EQ(Eigen::RowVector3d(m.V.row(v)), g.position(p[0], p[1], p[2])) << "vertex " << v;
  }
  EXPECT_NEAR(enclosed_volume(m.V, m.F), 4.0 / 3.0 * 0.5 * 0.25 * 2, 1e-12);
}

TEST(MarchingCubes, TinyAndDegenerateGridSizes) {
  for (const auto& s : std::vector<std::array<Index, 3>>{
           {0, 0, 0}, {1, 1, 1}, {1, 5, 5}, {5, 1, 5}, {5, 5, 1}, {2, 2, 1}}) {
    ScalarGrid g(s[0], s[1], s[2], {}, -1.0f);
    if (!g.values.empty()) g.values[0] = 1.0f;
    const TriMesh m = marching_cubes(g);
    EXPECT_EQ(m.V.rows(), 0);
    EXPECT_EQ(m.F.rows(), 0);
    EXPECT_EQ(m.V.cols(), 3);
  }
  // 2x2x2, one corner inside: one triangle at the three edge midpoints.
  ScalarGrid g(2, 2, 2, {}, 1.0f);
  g.at(0, 0, 0) = -1.0f;
  const TriMesh m = marching_cubes(g);
  ASSERT_EQ(m.F.rows(), 1);
  ASSERT_EQ(m.V.rows(), 3);
  EXPECT_TRUE(m.V.row(0).isApprox(Eigen::RowVector3d(0.5, 0, 0)));
  EXPECT_TRUE(m.V.row(1).isApprox(Eigen::RowVector3d(0, 0.5, 0)));
  EXPECT_TRUE(m.V.row(2).isApprox(Eigen::RowVector3d(0, 0, 0.5)));
  const Eigen::RowVector3d a = m.V.row(m.F(0, 0)), b = m.V.row(m.F(0, 1)), c = m.V.row(m.F(0, 2));
  EXPECT_GT((b - a).cross(c - a).dot(Eigen::RowVector3d(1, 1, 1)), 0);  // away from the corner
  // All inside or all outside: nothing.
  EXPECT_EQ(marching_cubes(ScalarGrid(2, 2, 2, {}, -1.0f)).F.rows(), 0);
  EXPECT_EQ(marching_cubes(ScalarGrid(2, 2, 2, {}, 1.0f)).F.rows(), 0);
}

TEST(MarchingCubes, NonCubicGridMatchesReferenceAndAxisOrder) {
  // 7x13x5 with a sphere elongated along y: checks the z-fastest layout against positions.
  const GridBox box{Eigen::RowVector3d(-1, -2, -0.5), Eigen::RowVector3d(1.0 / 3, 1.0 / 3, 0.25)};
  ScalarGrid g(7, 13, 5, box);
  for (Index i = 0; i < 7; ++i) {
    for (Index j = 0; j < 13; ++j) {
      for (Index k = 0; k < 5; ++k) {
        const Eigen::RowVector3d p = g.position(i, j, k);
        g.at(i, j, k) =
            static_cast<float>(std::sqrt(p[0] * p[0] + 0.25 * p[1] * p[1] + 4 * p[2] * p[2]) - 0.8);
      }
    }
  }
  const TriMesh m = marching_cubes(g);
  expect_closed_oriented(m);
  EXPECT_TRUE(genus0_check(m.F).ok);
  expect_identical(m, reference_marching_cubes(g.view(), 0.0f));
  // The extent follows the ellipsoid's semi-axes 0.8, 1.6, 0.4 (x, y, z).
  const Eigen::RowVector3d extent = m.V.colwise().maxCoeff() - m.V.colwise().minCoeff();
  EXPECT_NEAR(extent[0], 1.6, 0.2);
  EXPECT_NEAR(extent[1], 3.2, 0.3);
  EXPECT_NEAR(extent[2], 0.8, 0.1);
}

TEST(MarchingCubes, BoxOffsetAndSpacingPlaceTheSurface) {
  // Anisotropic spacing and an offset origin: the sphere comes out where the world-space SDF says.
  const Eigen::RowVector3d c(3.0, -2.0, 0.5);
  const double r = 0.6;
  const Index nx = 40, ny = 50, nz = 60;
  const GridBox box{c - Eigen::RowVector3d(1, 1, 1),
                    Eigen::RowVector3d(2.0 / (nx - 1), 2.0 / (ny - 1), 2.0 / (nz - 1))};
  ScalarGrid g(nx, ny, nz, box);
  for (Index i = 0; i < nx; ++i) {
    for (Index j = 0; j < ny; ++j) {
      for (Index k = 0; k < nz; ++k) {
        g.at(i, j, k) = static_cast<float>((g.position(i, j, k) - c).norm() - r);
      }
    }
  }
  const TriMesh m = marching_cubes(g);
  expect_closed_oriented(m);
  EXPECT_TRUE(m.V.colwise().mean().isApprox(c, 1e-3));
  for (Index v = 0; v < m.V.rows(); ++v) EXPECT_NEAR((m.V.row(v) - c).norm(), r, 2e-3);
  // A non-zero iso moves the surface to the r + iso level set.
  const TriMesh grown = marching_cubes(g, 0.1f);
  for (Index v = 0; v < grown.V.rows(); ++v)
    EXPECT_NEAR((grown.V.row(v) - c).norm(), r + 0.1, 2e-3);
  // grid_box_from_corners matches numpy.linspace.
  const GridBox b =
      grid_box_from_corners(Eigen::RowVector3d(-1, 0, 2), Eigen::RowVector3d(1, 4, 3), 5, 3, 2);
  EXPECT_TRUE(b.origin.isApprox(Eigen::RowVector3d(-1, 0, 2)));
  EXPECT_TRUE(b.spacing.isApprox(Eigen::RowVector3d(0.5, 2, 1)));
}

TEST(MarchingCubes, OutputIsIdenticalForAnyThreadCount) {
  const ScalarGrid sphere = sample(sphere_sdf({0.1, -0.05, 0.2}, 0.6), 45, 70, 130);
  const ScalarGrid noise = noise_grid(61, 41, 150, 7, false);
  for (const ScalarGrid* g : {&sphere, &noise}) {
    const TriMesh one = marching_cubes(*g, 0.0f, {1});
    for (int threads : {2, 3, 5}) expect_identical(one, marching_cubes(*g, 0.0f, {threads}));
  }
}

TEST(MarchingCubes, BatchedEqualsOneByOne) {
  std::vector<ScalarGrid> grids;
  grids.push_back(sample(sphere_sdf(Eigen::RowVector3d::Zero(), 0.5), 20, 20, 20));
  grids.push_back(noise_grid(7, 13, 5, 3, false));
  grids.push_back(ScalarGrid(1, 1, 1));
  grids.push_back(sample(torus_sdf(0.5, 0.2), 30, 31, 32));
  std::vector<ScalarGridView> views;
  for (const ScalarGrid& g : grids) views.push_back(g.view());
  for (int threads : {1, 2}) {
    const std::vector<TriMesh> meshes = marching_cubes(views, 0.0f, {threads});
    ASSERT_EQ(meshes.size(), grids.size());
    for (std::size_t s = 0; s < grids.size(); ++s) {
      expect_identical(meshes[s], marching_cubes(grids[s], 0.0f, {1}));
    }
  }
  // Large grids take the sequential path with threads inside each.
  std::vector<ScalarGrid> big = {sample(sphere_sdf(Eigen::RowVector3d::Zero(), 0.5), 70, 70, 70),
                                 noise_grid(66, 66, 66, 11, false)};
  const std::vector<TriMesh> meshes = marching_cubes({big[0].view(), big[1].view()}, 0.0f, {2});
  for (std::size_t s = 0; s < big.size(); ++s) {
    expect_identical(meshes[s], marching_cubes(big[s], 0.0f, {1}));
  }
  EXPECT_TRUE(marching_cubes(std::vector<ScalarGridView>{}).empty());
}

// Every ISA path (the copies ARAPD_ISA selects) gives the reference mesh, on sizes around the
// 64-sample words and the 16- and 8-lane vectors, with values exactly on iso, for 1 and 2
// threads, and finds a NaN anywhere in a row (the vector tails included).
class MarchingCubesSimd : public ::testing::TestWithParam<SimdLevel> {};

TEST_P(MarchingCubesSimd, EveryPathGivesTheReferenceMesh) {
  const SimdLevel level = GetParam();
  if (level > hardware_simd_level()) GTEST_SKIP() << "this CPU has no " << simd_level_name(level);
  const std::vector<std::array<Index, 3>> sizes = {{4, 5, 3},   {6, 7, 15},  {5, 4, 17},
                                                   {7, 5, 63},  {4, 6, 64},  {5, 5, 65},
                                                   {3, 9, 129}, {9, 4, 131}, {4, 3, 200}};
  std::uint64_t seed = 100;
  for (const auto& s : sizes) {
    for (const bool integer_values : {false, true}) {
      SCOPED_TRACE(std::to_string(s[0]) + "x" + std::to_string(s[1]) + "x" + std::to_string(s[2]));
      const ScalarGrid g = noise_grid(s[0], s[1], s[2], seed++, integer_values);
      const TriMesh reference = reference_marching_cubes(g.view(), 0.0f);
      for (int threads : {1, 2}) {
        MarchingCubesOptions options;
        options.num_threads = threads;
        options.simd = level;
        expect_identical(marching_cubes(g, 0.0f, options), reference);
      }
    }
  }
  const ScalarGrid sphere = sample(sphere_sdf({0.05, -0.1, 0.02}, 0.7), 41, 37, 99);
  MarchingCubesOptions options;
  options.simd = level;
  expect_identical(marching_cubes(sphere, 0.0f, options),
                   reference_marching_cubes(sphere.view(), 0.0f));
  for (const Index k : {Index{0}, Index{15}, Index{16}, Index{63}, Index{64}, Index{98}}) {
    ScalarGrid bad = sphere;
    bad.at(20, 36, k) = k % 2 ? INFINITY : std::nanf("");
    EXPECT_THROW(marching_cubes(bad, 0.0f, options), InputError) << "k = " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Paths, MarchingCubesSimd,
                         ::testing::Values(SimdLevel::kDefault, SimdLevel::kAvx2,
                                           SimdLevel::kAvx512),
                         [](const ::testing::TestParamInfo<SimdLevel>& info) {
                           return std::string(simd_level_name(info.param));
                         });

TEST(MarchingCubes, RejectsAnIsaPathAboveTheCpus) {
  if (hardware_simd_level() == SimdLevel::kAvx512) GTEST_SKIP() << "this CPU runs every path";
  MarchingCubesOptions options;
  options.simd = SimdLevel::kAvx512;
  EXPECT_THROW(marching_cubes(ScalarGrid(3, 3, 3), 0.0f, options), InputError);
}

TEST(MarchingCubes, RejectsBadInput) {
  ScalarGrid g = sample(sphere_sdf(Eigen::RowVector3d::Zero(), 0.5), 9, 10, 11);
  g.at(3, 4, 5) = std::nanf("");
  try {
    marching_cubes(g);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("[3, 4, 5]"), std::string::npos) << e.what();
  }
  g.at(3, 4, 5) = INFINITY;
  EXPECT_THROW(marching_cubes(g), InputError);
  g.at(3, 4, 5) = 0.5f;
  EXPECT_NO_THROW(marching_cubes(g));
  ScalarGrid bad_box = g;
  bad_box.box.spacing[1] = -0.1;
  EXPECT_THROW(marching_cubes(bad_box), InputError);
  bad_box.box.spacing[1] = 0.0;
  EXPECT_THROW(marching_cubes(bad_box), InputError);
  bad_box = g;
  bad_box.box.origin[2] = NAN;
  EXPECT_THROW(marching_cubes(bad_box), InputError);
  EXPECT_THROW(marching_cubes(g, NAN), InputError);
  ScalarGridView null_view{nullptr, 2, 2, 2, {}};
  EXPECT_THROW(marching_cubes(null_view), InputError);
  ScalarGridView negative{g.values.data(), -1, 2, 2, {}};
  EXPECT_THROW(marching_cubes(negative), InputError);
  // The batched form names the grid.
  ScalarGrid nan_grid(3, 3, 3);
  nan_grid.at(1, 1, 1) = NAN;
  try {
    marching_cubes(std::vector<ScalarGridView>{g.view(), nan_grid.view()});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("grid 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace arapd::geometry
