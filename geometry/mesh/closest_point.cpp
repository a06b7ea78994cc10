#include "geometry/mesh/closest_point.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nanoflann.hpp>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// nanoflann adaptor over the triangle centroids.
struct CentroidAdaptor {
  const MatrixX3d* centroids = nullptr;
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(centroids->rows()); }
  double kdtree_get_pt(std::uint32_t i, std::size_t d) const {
    return (*centroids)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using CentroidMetric = nanoflann::L2_Simple_Adaptor<double, CentroidAdaptor, double, std::uint32_t>;
using CentroidTree =
    nanoflann::KDTreeSingleIndexAdaptor<CentroidMetric, CentroidAdaptor, 3, std::uint32_t>;

void check_mesh(const TriMesh& mesh) {
  if (mesh.F.rows() == 0) throw InputError("closest_points_on_mesh: the mesh has no faces");
  if (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= mesh.V.rows())
    throw InputError("closest_points_on_mesh: a face index is outside the " +
                     std::to_string(mesh.V.rows()) + " vertices");
}

// Face f against the best so far (smaller distance, ties to the smaller index).
void consider(const TriMesh& mesh, const Eigen::Vector3d& p, Index f, ClosestPoint& best) {
  const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose();
  const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose();
  const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose();
  const Eigen::Vector3d bary = closest_barycentric(p, a, b, c);
  const double d = (bary[0] * a + bary[1] * b + bary[2] * c - p).norm();
  if (best.face < 0 || d < best.distance || (d == best.distance && f < best.face)) {
    best.face = f;
    best.barycentric = bary;
    best.distance = d;
  }
}

}  // namespace

Eigen::Vector3d closest_barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  Eigen::Vector3d bary(1 - v - w, v, w);
  bary = bary.cwiseMax(0.0);
  return bary / bary.sum();
}

std::vector<ClosestPoint> closest_points_on_mesh(const TriMesh& mesh,
                                                 const Eigen::Ref<const MatrixX3d>& points) {
  check_mesh(mesh);
  const MatrixX3d& V = mesh.V;
  const MatrixX3i& F = mesh.F;
  const Index n_faces = static_cast<Index>(F.rows());
  MatrixX3d centroids(n_faces, 3);
  double max_reach = 0;
  for (Index f = 0; f < n_faces; ++f) {
    centroids.row(f) = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))) / 3.0;
    for (int c = 0; c < 3; ++c)
      max_reach = std::max(max_reach, (V.row(F(f, c)) - centroids.row(f)).norm());
  }
  const CentroidAdaptor adaptor{&centroids};
  const CentroidTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  const Index n = static_cast<Index>(points.rows());
  std::vector<ClosestPoint> out(static_cast<std::size_t>(n));
#pragma omp parallel for schedule(dynamic, 64)
  for (Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = points.row(i).transpose();
    std::vector<std::uint32_t> index;
    std::vector<double> dist_sq;
    std::size_t k = std::min<std::size_t>(8, static_cast<std::size_t>(n_faces));
    ClosestPoint best;
    std::size_t checked = 0;  // neighbours already evaluated (results are sorted by distance)
    while (true) {
      index.resize(k);
      dist_sq.resize(k);
      const std::size_t found = tree.knnSearch(p.data(), k, index.data(), dist_sq.data());
      for (std::size_t r = checked; r < found; ++r)
        consider(mesh, p, static_cast<Index>(index[r]), best);
      checked = found;
      if (found >= static_cast<std::size_t>(n_faces) ||
          std::sqrt(dist_sq[found - 1]) > best.distance + max_reach)
        break;
      k = std::min<std::size_t>(2 * k, static_cast<std::size_t>(n_faces));
    }
    out[static_cast<std::size_t>(i)] = best;
  }
  return out;
}

std::vector<ClosestPoint> closest_points_on_mesh_brute_force(
    const TriMesh& mesh, const Eigen::Ref<const MatrixX3d>& points) {
  check_mesh(mesh);
  std::vector<ClosestPoint> out(static_cast<std::size_t>(points.rows()));
  for (Index i = 0; i < static_cast<Index>(points.rows()); ++i)
    for (Index f = 0; f < static_cast<Index>(mesh.F.rows()); ++f)
      consider(mesh, points.row(i).transpose(), f, out[static_cast<std::size_t>(i)]);
  return out;
}

}  // namespace arapd::geometry
