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
#include "geometry/core/error.h"
#include "geometry/mesh/closest_point.h"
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

// Fills up_vertices / up_weights: each removed vertex of the input at the closest point of the
// decimated surface (exact, geometry/mesh/closest_point.h), as the barycentric coordinates of
// that point in its triangle; a kept vertex maps to itself.
void compute_upsampling(const TriMesh& input, Decimation& out) {
  const Index n_in = static_cast<Index>(input.V.rows());
  out.up_vertices.resize(n_in, 3);
  out.up_weights.resize(n_in, 3);
  std::vector<Index> output_of(static_cast<std::size_t>(n_in), -1);
  for (Index k = 0; k < static_cast<Index>(out.kept.size()); ++k) output_of[out.kept[k]] = k;
  // Only the removed vertices are searched.
  std::vector<Index> removed;
  for (Index i = 0; i < n_in; ++i) {
    if (output_of[i] >= 0) {
      out.up_vertices.row(i).setConstant(output_of[i]);
      out.up_weights.row(i) << 1.0, 0.0, 0.0;
    } else {
      removed.push_back(i);
    }
  }
  MatrixX3d queries(static_cast<Index>(removed.size()), 3);
  for (std::size_t k = 0; k < removed.size(); ++k) queries.row(Index(k)) = input.V.row(removed[k]);
  const std::vector<ClosestPoint> closest = closest_points_on_mesh(out.mesh, queries);
  for (std::size_t k = 0; k < removed.size(); ++k) {
    out.up_vertices.row(removed[k]) = out.mesh.F.row(closest[k].face);
    out.up_weights.row(removed[k]) = closest[k].barycentric.transpose();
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
