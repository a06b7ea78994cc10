#pragma once
// The case table of marching_cubes: for each of the 256 inside/outside patterns of a cube's
// corners, the triangles (as triples of cube edges) that separate inside from outside.
//
// The classic table of Lorensen & Cline (1987), as reproduced by Bourke, resolves an ambiguous
// face (two diagonally opposite corners inside, two outside) differently in complementary cases,
// so two cubes sharing that face can disagree and leave a hole (Duerst 1988; Nielson & Hamann
// 1991). This table is instead *generated* (marching_cubes_table.cpp) from one rule that looks at
// a face's four corner signs only, so neighbouring cubes always agree:
//   on an ambiguous face the inside corners are kept apart (each is cut off by its own segment).
// Equivalently, the surface separates the 6-connected components of the inside samples (digital
// topology with 6-connectivity inside and 18-connectivity outside). The face segments are chained
// into closed loops and each loop is triangulated without a diagonal between two points of one
// cube face, so every mesh edge lies either on one cube face (shared with exactly one neighbour
// cube) or inside one cube: closed surfaces come out as closed 2-manifolds.
//
// The table is plain data so a GPU port can upload it and reproduce the CPU topology exactly.

#include <array>
#include <cstdint>

namespace arapd::geometry {

// Corner c of a cube at grid cell (i, j, k) is sample (i + dx, j + dy, k + dz) with
// dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1. A cube's case is the 8-bit number whose bit
// c is set when corner c is inside (value < iso).
constexpr int kCubeCorners = 8;
constexpr int kCubeEdges = 12;

// Cube edge e = 4 * axis + m runs along `axis` (0 = x, 1 = y, 2 = z) from corner
// kCubeEdgeCorner[e][0] (offset 0 along axis) to kCubeEdgeCorner[e][1]; m holds the offsets
// along the two other axes, lower axis in bit 0.
constexpr std::array<std::array<int, 2>, kCubeEdges> kCubeEdgeCorner = {{
    {0, 1},
    {2, 3},
    {4, 5},
    {6, 7},  // x edges: m = dy | dz << 1
    {0, 2},
    {1, 3},
    {4, 6},
    {5, 7},  // y edges: m = dx | dz << 1
    {0, 4},
    {1, 5},
    {2, 6},
    {3, 7},  // z edges: m = dx | dy << 1
}};

constexpr int cube_edge_axis(int e) {
  return e / 4;
}

struct MarchingCubesTable {
  // Most triangles any case emits (checked when the table is generated).
  static constexpr int kMaxTriangles = 5;

  // num_triangles[code]: triangles of case `code`; 0 for codes 0 and 255 only.
  std::array<std::uint8_t, 256> num_triangles{};
  // triangles[code][3 t + c]: cube edge of corner c of triangle t. The corners run
  // counter-clockwise seen from outside: (p1 - p0) x (p2 - p0) points from inside to outside.
  std::array<std::array<std::int8_t, 3 * kMaxTriangles>, 256> triangles{};
};

// The table, generated once on first use (thread-safe) and then shared.
const MarchingCubesTable& marching_cubes_table();

}  // namespace arapd::geometry
