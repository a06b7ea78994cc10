#pragma once
// Exact closest points on a triangle mesh's surface: for each query point, the triangle holding
// the point of the surface nearest to it, its barycentric coordinates and the distance. Used for
// the decimation's upsampling weights (geometry/mesh/decimate.h) and for point-to-surface
// distances of the implicit path's evaluation (learn/evaluation/evaluate.h).
//
// Exact, not approximate: with R the largest distance from a triangle's centroid to its corners,
// a triangle nearer than the best distance d found so far has its centroid within d + R of the
// query, so the k nearest centroids (a nanoflann KD-tree) suffice once the k-th is farther than
// d + R; k doubles until it is. Ties go to the smaller face index.

#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

struct ClosestPoint {
  Index face = -1;                             // row of mesh.F
  Eigen::Vector3d barycentric{1.0, 0.0, 0.0};  // for F(face, 0..2), sum 1, each >= 0
  double distance = 0.0;                       // Euclidean, the mesh's units
};

// Barycentric coordinates (for a, b, c) of the point of triangle abc closest to p (Ericson,
// "Real-Time Collision Detection", section 5.1.5: Voronoi regions of vertices, edges, face).
Eigen::Vector3d closest_barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// One result per row of `points` (#P by 3). Parallel over the points (OpenMP). Throws InputError
// when the mesh has no faces or a face index is out of range.
std::vector<ClosestPoint> closest_points_on_mesh(const TriMesh& mesh,
                                                 const Eigen::Ref<const MatrixX3d>& points);

// The reference: every triangle for every point (tests).
std::vector<ClosestPoint> closest_points_on_mesh_brute_force(
    const TriMesh& mesh, const Eigen::Ref<const MatrixX3d>& points);

}  // namespace arapd::geometry
