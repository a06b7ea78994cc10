#include "geometry/mesh/decimate.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <nanoflann.hpp>

#include "geometry/core/error.h"
#include "geometry/mesh/openmesh_convert.h"
#include "geometry/mesh/surface_topology.h"

namespace arapd::geometry {
namespace {

using detail::OmMesh;
using Decimater = OpenMesh::Decimater::DecimaterT<OmMesh>;
using QuadricHandle = OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle;
using NormalFlippingHandle = OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle;
using AspectRatioHandle = OpenMesh::Decimater::ModAspectRatioT<OmMesh>::Handle;

// Rejects what OpenMesh's halfedge structure cannot hold or the decimater would mishandle.
void check_input(const TriMesh& mesh, Index target_vertices) {
  const Index n = static_cast<Index>(mesh.V.rows());
  if (mesh.F.rows() == 0) throw InputError("decimate: the mesh has no faces");
  if (target_vertices < 4) {
    throw InputError("decimate: target_vertices must be >= 4, got " +
                     std::to_string(target_vertices));
  }
  for (Index i = 0; i < n; ++i) {
    if (!mesh.V.row(i).allFinite()) {
      throw InputError("decimate: vertex " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
  std::vector<char> used(static_cast<std::size_t>(n), 0);
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index v = mesh.F(f, c);
      if (v < 0 || v >= n) {
        throw InputError("decimate: face " + std::to_string(f) + " has index " + std::to_string(v) +
                         " outside [0, " + std::to_string(n) + ")");
      }
      used[static_cast<std::size_t>(v)] = 1;
    }
  }
  for (Index i = 0; i < n; ++i) {
    if (!used[static_cast<std::size_t>(i)]) {
      throw InputError("decimate: vertex " + std::to_string(i) + " is used by no face");
    }
  }
  const SurfaceTopology topo = surface_topology(mesh.F);
  ComponentTopology sum;
  for (const ComponentTopology& c : topo.per_component) {
    sum.num_degenerate_faces += c.num_degenerate_faces;
    sum.num_non_manifold_edges += c.num_non_manifold_edges;
    sum.num_misoriented_edges += c.num_misoriented_edges;
    sum.num_non_manifold_vertices += c.num_non_manifold_vertices;
  }
  const auto fail = [](Index count, const char* what) {
    if (count > 0) {
      throw InputError("decimate: the mesh must be an oriented edge-manifold surface, but has " +
                       std::to_string(count) + " " + what);
    }
  };
  fail(sum.num_degenerate_faces, "degenerate faces (a repeated vertex index)");
  fail(sum.num_non_manifold_edges, "non-manifold edges (in three or more faces)");
  fail(sum.num_misoriented_edges, "inconsistently oriented edges");
  fail(sum.num_non_manifold_vertices, "non-manifold vertices (several fans)");
}

OmMesh to_openmesh(const TriMesh& mesh) {
  OmMesh om;
  const Index n = static_cast<Index>(mesh.V.rows());
  std::vector<OmMesh::VertexHandle> vh(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    vh[i] = om.add_vertex(OmMesh::Point(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)));
  }
  detail::OpenMeshErrorCapture capture;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    const auto fh = om.add_face(vh[mesh.F(f, 0)], vh[mesh.F(f, 1)], vh[mesh.F(f, 2)]);
    if (!fh.is_valid()) {
      throw InputError("decimate: OpenMesh cannot add face " + std::to_string(f) +
                       " (non-manifold configuration): " + capture.text());
    }
  }
  return om;
}

// Runs one decimater over `om` until it has `target` undeleted vertices or no legal collapse is
// left; returns the number of collapses performed.
std::size_t run_decimater(OmMesh& om, std::size_t num_collapses, const DecimateOptions& options,
                          bool use_aspect_ratio) {
  Decimater decimater(om);
  QuadricHandle quadric;
  decimater.add(quadric);  // priority module: the quadric error of the collapse
  NormalFlippingHandle normal_flipping;
  if (options.max_normal_deviation_degrees > 0) {
    decimater.add(normal_flipping);
    decimater.module(normal_flipping)
        .set_max_normal_deviation(options.max_normal_deviation_degrees);
  }
  AspectRatioHandle aspect_ratio;
  if (use_aspect_ratio) {
    decimater.add(aspect_ratio);
    decimater.module(aspect_ratio).set_aspect_ratio(static_cast<float>(options.max_aspect_ratio));
  }
  if (!decimater.initialize()) throw InputError("decimate: OpenMesh's decimater failed to start");
  return decimater.decimate(num_collapses);
}

// Barycentric coordinates (for a, b, c) of the point of triangle abc closest to p (Ericson,
// "Real-Time Collision Detection", section 5.1.5: Voronoi regions of vertices, edges, face).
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

// nanoflann adaptor over the triangle centroids of the decimated mesh.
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

// Fills up_vertices / up_weights. The nearest triangle is found exactly: with R the largest
// distance from a centroid to its triangle's corners, a triangle closer than the best found so
// far (distance d) has its centroid within d + R, so the k nearest centroids suffice once the
// k-th is farther than that; k doubles until it is.
void compute_upsampling(const TriMesh& input, Decimation& out) {
  const MatrixX3d& V = out.mesh.V;
  const MatrixX3i& F = out.mesh.F;
  const Index n_in = static_cast<Index>(input.V.rows());
  const Index n_faces = static_cast<Index>(F.rows());
  MatrixX3d centroids(n_faces, 3);
  double max_reach = 0;
  for (Index f = 0; f < n_faces; ++f) {
    centroids.row(f) = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))) / 3.0;
    for (int c = 0; c < 3; ++c) {
      max_reach = std::max(max_reach, (V.row(F(f, c)) - centroids.row(f)).norm());
    }
  }
  const CentroidAdaptor adaptor{&centroids};
  const CentroidTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));

  out.up_vertices.resize(n_in, 3);
  out.up_weights.resize(n_in, 3);
  std::vector<Index> output_of(static_cast<std::size_t>(n_in), -1);
  for (Index k = 0; k < static_cast<Index>(out.kept.size()); ++k) output_of[out.kept[k]] = k;

#pragma omp parallel for schedule(dynamic, 64)
  for (Index i = 0; i < n_in; ++i) {
    if (output_of[i] >= 0) {
      out.up_vertices.row(i).setConstant(output_of[i]);
      out.up_weights.row(i) << 1.0, 0.0, 0.0;
      continue;
    }
    const Eigen::Vector3d p = input.V.row(i).transpose();
    std::vector<std::uint32_t> index;
    std::vector<double> dist_sq;
    std::size_t k = std::min<std::size_t>(8, static_cast<std::size_t>(n_faces));
    double best = std::numeric_limits<double>::infinity();
    Index best_face = -1;
    Eigen::Vector3d best_bary(1, 0, 0);
    std::size_t checked = 0;  // neighbours already evaluated (results are sorted by distance)
    while (true) {
      index.resize(k);
      dist_sq.resize(k);
      const std::size_t found = tree.knnSearch(p.data(), k, index.data(), dist_sq.data());
      for (std::size_t r = checked; r < found; ++r) {
        const Index f = static_cast<Index>(index[r]);
        const Eigen::Vector3d bary = closest_barycentric(
            p, V.row(F(f, 0)).transpose(), V.row(F(f, 1)).transpose(), V.row(F(f, 2)).transpose());
        const Eigen::Vector3d q = bary[0] * V.row(F(f, 0)).transpose() +
                                  bary[1] * V.row(F(f, 1)).transpose() +
                                  bary[2] * V.row(F(f, 2)).transpose();
        const double d = (q - p).norm();
        if (d < best || (d == best && f < best_face)) {
          best = d;
          best_face = f;
          best_bary = bary;
        }
      }
      checked = found;
      if (found >= static_cast<std::size_t>(n_faces) ||
          std::sqrt(dist_sq[found - 1]) > best + max_reach) {
        break;
      }
      k = std::min<std::size_t>(2 * k, static_cast<std::size_t>(n_faces));
    }
    out.up_vertices.row(i) = F.row(best_face);
    out.up_weights.row(i) = best_bary.transpose();
  }
}

}  // namespace

Eigen::SparseMatrix<double> Decimation::downsampling_matrix(Index num_input_vertices) const {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(kept.size());
  for (std::size_t k = 0; k < kept.size(); ++k) {
    triplets.emplace_back(static_cast<int>(k), kept[k], 1.0);
  }
  Eigen::SparseMatrix<double> D(static_cast<Eigen::Index>(kept.size()), num_input_vertices);
  D.setFromTriplets(triplets.begin(), triplets.end());
  return D;
}

Eigen::SparseMatrix<double> Decimation::upsampling_matrix() const {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<std::size_t>(3 * up_vertices.rows()));
  for (Index i = 0; i < up_vertices.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      if (up_weights(i, c) != 0) triplets.emplace_back(i, up_vertices(i, c), up_weights(i, c));
    }
  }
  Eigen::SparseMatrix<double> U(up_vertices.rows(), static_cast<Eigen::Index>(kept.size()));
  U.setFromTriplets(triplets.begin(), triplets.end());  // duplicates are summed
  return U;
}

Decimation decimate(const TriMesh& mesh, Index target_vertices, const DecimateOptions& options) {
  check_input(mesh, target_vertices);
  const Index n_in = static_cast<Index>(mesh.V.rows());
  Decimation out;
  if (target_vertices >= n_in) {
    out.mesh = mesh;
    out.kept.resize(static_cast<std::size_t>(n_in));
    for (Index i = 0; i < n_in; ++i) out.kept[i] = i;
    if (options.compute_upsampling) {
      out.up_vertices.resize(n_in, 3);
      out.up_weights.resize(n_in, 3);
      for (Index i = 0; i < n_in; ++i) {
        out.up_vertices.row(i).setConstant(i);
        out.up_weights.row(i) << 1.0, 0.0, 0.0;
      }
    }
    return out;
  }

  OmMesh om = to_openmesh(mesh);
  om.request_face_normals();  // ModNormalFlippingT compares stored against simulated normals
  om.update_face_normals();
  // Each vertex remembers its input index: the second pass below needs a garbage-collected
  // mesh, which renumbers the handles.
  OpenMesh::VPropHandleT<Index> input_index;
  om.add_property(input_index);
  for (const auto vh : om.vertices()) om.property(input_index, vh) = vh.idx();
  const std::size_t wanted = static_cast<std::size_t>(n_in - target_vertices);
  std::size_t done = run_decimater(om, wanted, options, options.max_aspect_ratio > 0);
  if (done < wanted && options.max_aspect_ratio > 0) {
    // The aspect-ratio bound ran out of collapses: finish under the quadric and normal bounds.
    // A decimater must start on a mesh without deleted elements (ModQuadricT::initialize reads
    // every face, and the deleted ones crash it: seen on the animal template).
    om.garbage_collection();
    om.update_face_normals();
    done += run_decimater(om, wanted - done, options, false);
  }
  if (done < wanted) {
    throw InputError("decimate: no legal collapse left at " + std::to_string(n_in - done) +
                     " vertices, target " + std::to_string(target_vertices));
  }

  // The surviving vertices in ascending input index (garbage collection may have reordered the
  // handles), so `kept` ascends.
  std::vector<std::pair<Index, int>> survivors;  // (input index, handle index)
  for (const auto vh : om.vertices())
    if (!om.status(vh).deleted()) survivors.emplace_back(om.property(input_index, vh), vh.idx());
  std::sort(survivors.begin(), survivors.end());
  std::vector<Index> output_of(static_cast<std::size_t>(om.n_vertices()), -1);
  for (const auto& [input, handle] : survivors) {
    output_of[static_cast<std::size_t>(handle)] = static_cast<Index>(out.kept.size());
    out.kept.push_back(input);
  }
  out.mesh.V.resize(static_cast<Eigen::Index>(out.kept.size()), 3);
  for (std::size_t k = 0; k < out.kept.size(); ++k) {
    out.mesh.V.row(static_cast<Eigen::Index>(k)) = mesh.V.row(out.kept[k]);
  }
  std::vector<Index> faces;
  faces.reserve(om.n_faces() * 3);
  for (const auto fh : om.faces()) {
    if (om.status(fh).deleted()) continue;
    for (const auto vh : om.fv_range(fh)) faces.push_back(output_of[vh.idx()]);
  }
  out.mesh.F =
      Eigen::Map<const MatrixX3i>(faces.data(), static_cast<Eigen::Index>(faces.size() / 3), 3);
  if (options.compute_upsampling) compute_upsampling(mesh, out);
  return out;
}

}  // namespace arapd::geometry
