#include "geometry/kernels/marching_cubes_table.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace arapd::geometry {
namespace {

// Integer geometry of the unit cube scaled by 2, so that edge midpoints have integer coordinates
// and every orientation test and cost below is exact (the table must not depend on rounding).
struct Vec3i {
  int x, y, z;
  int operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
};
Vec3i operator-(const Vec3i& a, const Vec3i& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
Vec3i cross(const Vec3i& a, const Vec3i& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
int dot(const Vec3i& a, const Vec3i& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}

int corner_offset(int c, int axis) {
  return (c >> axis) & 1;
}
Vec3i corner_position(int c) {
  return {2 * (c & 1), 2 * ((c >> 1) & 1), 2 * ((c >> 2) & 1)};
}
Vec3i edge_midpoint(int e) {
  const Vec3i p = corner_position(kCubeEdgeCorner[e][0]);
  const Vec3i q = corner_position(kCubeEdgeCorner[e][1]);
  return {(p.x + q.x) / 2, (p.y + q.y) / 2, (p.z + q.z) / 2};
}

// The cube edge joining corners a and b (which differ in exactly one bit).
int edge_between(int a, int b) {
  for (int e = 0; e < kCubeEdges; ++e) {
    const auto& c = kCubeEdgeCorner[e];
    if ((c[0] == a && c[1] == b) || (c[0] == b && c[1] == a)) return e;
  }
  throw std::logic_error("marching_cubes_table: corners " + std::to_string(a) + " and " +
                         std::to_string(b) + " share no edge");
}

// True when cube edges e1 and e2 lie on a common cube face. Such a pair must never be joined by
// a triangulation diagonal: the two cubes sharing that face would both see the pair and the mesh
// edge could end up in four triangles.
bool edges_share_face(int e1, int e2) {
  const int a1 = cube_edge_axis(e1), a2 = cube_edge_axis(e2);
  const int c1 = kCubeEdgeCorner[e1][0], c2 = kCubeEdgeCorner[e2][0];
  for (int b = 0; b < 3; ++b) {
    if (b == a1 || b == a2) continue;
    if (corner_offset(c1, b) == corner_offset(c2, b)) return true;
  }
  return false;
}

// Triangulates the closed loop `loop` (cube edges, counter-clockwise about the outward normal)
// into loop.size() - 2 triangles, minimising the sum of squared diagonal lengths among the
// triangulations with no forbidden diagonal (dynamic programming over sub-polygons, as for the
// minimum-weight triangulation of a polygon). Ties go to the smallest split vertex.
void triangulate_loop(const std::vector<int>& loop, std::vector<int>& triangles) {
  const int n = static_cast<int>(loop.size());
  constexpr long kForbidden = std::numeric_limits<long>::max() / 4;
  auto chord = [&](int a, int b) -> long {
    if (b == a + 1 || (a == 0 && b == n - 1)) return 0;  // a side of the loop
    if (edges_share_face(loop[a], loop[b])) return kForbidden;
    const Vec3i d = edge_midpoint(loop[a]) - edge_midpoint(loop[b]);
    return dot(d, d);
  };
  std::vector<long> cost(n * n, 0);
  std::vector<int> split(n * n, -1);
  for (int len = 2; len < n; ++len) {
    for (int i = 0; i + len < n; ++i) {
      const int j = i + len;
      long best = kForbidden;
      for (int k = i + 1; k < j; ++k) {
        const long c = cost[i * n + k] + cost[k * n + j] + chord(i, k) + chord(k, j);
        if (c < best) {
          best = c;
          split[i * n + j] = k;
        }
      }
      cost[i * n + j] = best;
    }
  }
  if (cost[n - 1] >= kForbidden) {
    throw std::logic_error("marching_cubes_table: a loop of " + std::to_string(n) +
                           " points has no admissible triangulation");
  }
  // Emit in loop order (i < k < j keeps the loop's orientation).
  std::vector<std::pair<int, int>> stack{{0, n - 1}};
  while (!stack.empty()) {
    const auto [i, j] = stack.back();
    stack.pop_back();
    if (j - i < 2) continue;
    const int k = split[i * n + j];
    triangles.insert(triangles.end(), {loop[i], loop[k], loop[j]});
    stack.push_back({k, j});
    stack.push_back({i, k});
  }
}

// Builds the triangles of one case.
std::vector<int> case_triangles(int code) {
  auto inside = [code](int c) {
    return ((code >> c) & 1) != 0;
  };
  // next[e]: the crossing point that follows e on the surface boundary loop, or -1.
  std::array<int, kCubeEdges> next;
  next.fill(-1);
  auto add_segment = [&](int e_from, int e_to) {
    if (next[e_from] != -1) throw std::logic_error("marching_cubes_table: point on two segments");
    next[e_from] = e_to;
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      // The face's corners in cyclic order, and its outward normal (scaled).
      std::array<int, 4> fc;
      const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int q = 0; q < 4; ++q) fc[q] = (side << axis) | (uv[q][0] << u) | (uv[q][1] << v);
      Vec3i normal{0, 0, 0};
      (axis == 0 ? normal.x : axis == 1 ? normal.y : normal.z) = side ? 1 : -1;
      // Segment p -> q cutting off inside corner c, oriented so that the surface normal n, the
      // segment t and the face normal m satisfy t = n x m; this makes the loops counter-clockwise
      // about n. With n pointing from c outwards: ((q - p) x (c - p)) . m < 0.
      auto oriented = [&](int ep, int eq, int c) {
        const Vec3i p = edge_midpoint(ep), q = edge_midpoint(eq);
        const int s = dot(cross(q - p, corner_position(c) - p), normal);
        if (s == 0) throw std::logic_error("marching_cubes_table: degenerate face segment");
        if (s < 0) {
          add_segment(ep, eq);
        } else {
          add_segment(eq, ep);
        }
      };
      std::vector<int> crossed;  // face edges (q, q + 1) whose corners differ, in cyclic order
      for (int q = 0; q < 4; ++q) {
        if (inside(fc[q]) != inside(fc[(q + 1) % 4])) crossed.push_back(q);
      }
      if (crossed.size() == 2) {
        int c = -1;
        for (int q = 0; q < 4 && c < 0; ++q) {
          if (inside(fc[q])) c = fc[q];
        }
        oriented(edge_between(fc[crossed[0]], fc[(crossed[0] + 1) % 4]),
                 edge_between(fc[crossed[1]], fc[(crossed[1] + 1) % 4]), c);
      } else if (crossed.size() == 4) {
        // Ambiguous face: the rule of this table, keep the inside corners apart.
        for (int q = 0; q < 4; ++q) {
          if (!inside(fc[q])) continue;
          const int prev = fc[(q + 3) % 4], next_corner = fc[(q + 1) % 4];
          oriented(edge_between(prev, fc[q]), edge_between(fc[q], next_corner), fc[q]);
        }
      }
    }
  }
  std::vector<int> triangles;
  std::array<bool, kCubeEdges> visited{};
  for (int e = 0; e < kCubeEdges; ++e) {
    if (next[e] < 0 || visited[e]) continue;
    std::vector<int> loop;
    for (int x = e; !visited[x]; x = next[x]) {
      if (next[x] < 0) throw std::logic_error("marching_cubes_table: open loop");
      visited[x] = true;
      loop.push_back(x);
    }
    if (loop.size() < 3) throw std::logic_error("marching_cubes_table: loop shorter than 3");
    triangulate_loop(loop, triangles);
  }
  return triangles;
}

MarchingCubesTable generate_table() {
  MarchingCubesTable table;
  for (int code = 0; code < 256; ++code) {
    const std::vector<int> t = case_triangles(code);
    const int n = static_cast<int>(t.size()) / 3;
    if (n > MarchingCubesTable::kMaxTriangles) {
      throw std::logic_error("marching_cubes_table: case " + std::to_string(code) + " has " +
                             std::to_string(n) + " triangles, more than kMaxTriangles");
    }
    table.num_triangles[code] = static_cast<std::uint8_t>(n);
    table.triangles[code].fill(-1);
    for (int x = 0; x < 3 * n; ++x) table.triangles[code][x] = static_cast<std::int8_t>(t[x]);
  }
  return table;
}

}  // namespace

const MarchingCubesTable& marching_cubes_table() {
  static const MarchingCubesTable table = generate_table();
  return table;
}

}  // namespace arapd::geometry
