#pragma once
// Quadric-error mesh decimation (Garland & Heckbert 1997) through OpenMesh's decimater, with the
// down/up-sampling data of a mesh-pooling hierarchy (Ranjan et al. 2018, "Generating 3D faces
// using convolutional mesh autoencoders" (COMA), section 3.2; DESIGN.md section 4: the sampling
// matrices of the Chebyshev decoder come from this decimater, not from psbody).
//
// Conventions:
// - Every collapse is a halfedge collapse v0 -> v1: v0 disappears and v1 keeps its input position
//   (no optimal placement). The output vertices are therefore a subset of the input vertices, in
//   input order, at their input positions; `kept` names them.
// - Down-sampling (COMA's D, #V_out by #V_in): output vertex k is input vertex kept[k].
// - Up-sampling (COMA's U, #V_in by #V_out): input vertex i is the barycentric combination
//   sum_c up_weights(i, c) * V_out(up_vertices(i, c)). A kept vertex maps to itself (weights
//   (1, 0, 0), all three indices its own); a removed vertex maps to the closest point of the
//   decimated surface, on the output triangle nearest to it (exact nearest search; ties go to the
//   lower triangle index).
// - Topology: OpenMesh refuses collapses that break the link condition, so a closed genus-g
//   edge-manifold input stays closed, genus g and edge-manifold; boundaries stay boundaries.

#include <vector>

#include <Eigen/SparseCore>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct DecimateOptions {
  // Refuse a collapse that turns the normal of any triangle around the removed vertex by more
  // than this angle (degrees; OpenMesh's ModNormalFlippingT). Keeps the surface from folding
  // over itself. <= 0 disables the check.
  double max_normal_deviation_degrees = 60.0;
  // Refuse a collapse that creates a triangle whose aspect ratio (longest edge over the height
  // onto it) exceeds this (OpenMesh's ModAspectRatioT): no slivers. <= 0 disables the check.
  // When the target cannot be reached under it, decimation goes on without it.
  double max_aspect_ratio = 10.0;
  // Compute up_vertices / up_weights (one nearest-triangle search per removed vertex). Off, they
  // are left empty.
  bool compute_upsampling = true;
};

struct Decimation {
  TriMesh
      mesh;  // the decimated mesh: #V_out = target vertices, consistently oriented like the input
  std::vector<Index> kept;  // #V_out entries, ascending: input index of each output vertex
  MatrixX3i up_vertices;    // #V_in by 3 output vertex indices (empty without upsampling)
  MatrixX3d up_weights;     // #V_in by 3 barycentric weights, >= 0, rows sum to 1

  // COMA's down-sampling matrix D: #V_out by #V_in, D(k, kept[k]) = 1, so V_out = D * V_in.
  Eigen::SparseMatrix<double> downsampling_matrix(Index num_input_vertices) const;
  // COMA's up-sampling matrix U: #V_in by #V_out, U(i, up_vertices(i, c)) += up_weights(i, c).
  Eigen::SparseMatrix<double> upsampling_matrix() const;
};

// Decimates `mesh` (V #V by 3, F #F by 3, counter-clockwise seen from outside) to exactly
// target_vertices vertices by quadric-error halfedge collapses, cheapest first. A target >= #V
// returns the input unchanged (identity maps).
// Throws InputError when the mesh has a non-finite coordinate, an index out of range, no faces,
// a degenerate face, a non-manifold edge or vertex, inconsistently oriented neighbours or an
// isolated vertex; when target_vertices < 4; or when no legal collapse is left before the target
// is reached (the message gives the count reached).
Decimation decimate(const TriMesh& mesh, Index target_vertices,
                    const DecimateOptions& options = {});

}  // namespace arapd::geometry
