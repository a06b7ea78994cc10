#pragma once
// Marching cubes (Lorensen & Cline 1987) on dense float32 grids: the surface of the implicit
// decoder's SDF (DESIGN.md section 3, kernel `marching_cubes(grids, iso, box)`), whose topology
// Stage III checks (paper section "Implicit generative model": w(z) = 0 unless genus 0).
//
// Conventions:
// - Grid layout and sample positions: see geometry/core/scalar_grid.h (z fastest, numpy C order of
// an
//   (nx, ny, nz) array; sample (i, j, k) at origin + (i, j, k) * spacing).
// - Inside is value < iso (signed-distance convention: negative inside). A sample with value ==
//   iso exactly counts as *outside*, always, so every cube and face sees the same signs and the
//   output stays watertight. Such a sample receives the crossing vertex of each crossed edge
//   that ends at it (interpolation parameter exactly 1 or 0), so vertices of several edges can
//   coincide in space and triangles can have zero area; the mesh is still a closed 2-manifold
//   combinatorially, and no position is NaN. With no value equal to iso, no two vertices coincide.
// - Orientation: triangles are counter-clockwise seen from outside, so (v1 - v0) x (v2 - v0)
//   points from inside (value < iso) to outside; enclosed_volume is positive for a closed surface.
// - Welded: exactly one vertex per crossed grid edge, shared by the (up to four) cubes around it.
// - Watertight: the case table (geometry/kernels/marching_cubes_table.h) resolves ambiguous faces
// from the
//   face's own four signs (inside corners kept apart), so neighbouring cubes agree; a surface that
//   does not reach the grid boundary comes out closed (every edge in exactly two triangles, each
//   directed edge once). Where inside samples touch the boundary layer the mesh is open there.
//
// Output order (identical for any thread count, and what a GPU port must reproduce):
// - Vertices: one per grid edge {p, p + e_axis} whose ends differ in sign, sorted by the key
//   ((i * ny + j) * 3 + axis) * nz + k of its lower end p = (i, j, k), axis 0 = x, 1 = y, 2 = z.
//   Position: p + t e_axis (in grid units, then mapped through the box), with
//   t = (iso - value(p)) / (value(p + e_axis) - value(p)) computed in double.
// - Triangles: sorted by cube (i, j, k) (k fastest), then in table order within a cube.
//
// Algorithm: classify + prefix scan + generate, over rows (i, j) of the grid. (1) each sample's
// sign becomes one bit of a per-row bit mask; (2) per row, crossed edges are popcounts of XORs of
// neighbouring masks, and the triangle count sums the case table over the cubes that are neither
// all inside nor all outside (found 64 at a time with bit operations); (3) an exclusive prefix
// scan of the counts gives every row its first vertex and triangle index; (4) each row writes its
// vertices and triangles at those indices. Rows are split into contiguous slabs (along x, then
// y), one per OpenMP thread; a slab also classifies the ny + 1 rows after it (its halo), so the
// only synchronisation is the serial scan over slab totals between two parallel loops. A GPU
// port maps (1)-(2) to one thread per row or cube, (3) to a device scan, (4) to the same writes.
// Passes (1), (2) and (4) have one copy per ISA path (geometry/core/simd_level.h): AVX-512 / AVX2
// compares for (1), POPCNT and BMI2 for the bit arithmetic of (2) and (4), and a baseline x86-64
// copy; all give the same mesh. (4) finds a cube's 12 vertex indices from 8 prefix popcounts (the
// edge lists at k; an edge at k + 1 is the next vertex of its list when the list crosses at k).

#include <vector>

#include "geometry/core/scalar_grid.h"
#include "geometry/core/simd_level.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

struct MarchingCubesOptions {
  // OpenMP threads to use; 0 = omp_get_max_threads(). The output does not depend on it.
  int num_threads = 0;
  // Instruction set of the classification and bit passes (default: best_simd_level(), which
  // ARAPD_ISA caps); a level above hardware_simd_level() is rejected. The output does not depend
  // on it.
  SimdLevel simd = best_simd_level();
};

// Extracts the iso-surface {value = iso} of `grid` (nx by ny by nz float32 samples, z fastest) as
// a welded triangle mesh: V is #V by 3 positions in the units of grid.box, F is #F by 3 indices,
// ordered and oriented as described above. A grid with fewer than 2 samples along some axis has
// no cubes and gives an empty mesh.
// Throws InputError when a size is negative, values is null for a non-empty grid, the box has a
// non-finite origin or a spacing that is not finite and > 0, iso is not finite, a sample is NaN or
// infinite (the message names the first such sample), or the mesh would exceed 2^31 - 1 vertices
// or triangles.
TriMesh marching_cubes(const ScalarGridView& grid, float iso = 0.0f,
                       const MarchingCubesOptions& options = {});

inline TriMesh marching_cubes(const ScalarGrid& grid, float iso = 0.0f,
                              const MarchingCubesOptions& options = {}) {
  return marching_cubes(grid.view(), iso, options);
}

// Batched: meshes[s] = marching_cubes(grids[s], iso). Many small grids run one per thread, few
// large ones one after another with the threads inside each; the result is the same either way.
// An InputError names the index of the offending grid.
std::vector<TriMesh> marching_cubes(const std::vector<ScalarGridView>& grids, float iso = 0.0f,
                                    const MarchingCubesOptions& options = {});

}  // namespace arapd::geometry
