#include "geometry/collection/point_collection.h"

#include <cmath>
#include <exception>
#include <sstream>
#include <string>
#include <vector>

#include "geometry/body/body_family_internal.h"
#include "geometry/core/error.h"
#include "geometry/mesh/sample_surface.h"

namespace arapd::geometry {
namespace {

// Partial views: the viewpoint sits at this many times the shape's extent (bounding-box
// diagonal) from its bounding-box centre.
constexpr double kViewDistance = 3.0;
// Partial views: candidates drawn per round, as a multiple of the points still missing (about
// half of a closed surface faces any outside viewpoint).
constexpr double kCandidateFactor = 2.5;
// Partial views: give up after this many rounds (never reached for a closed surface).
constexpr int kMaxRounds = 64;

// Samples of one shape. Without a partial view these are sample_surface(seed + k) as they come.
// With one, the viewpoint direction is uniform on the sphere and a sample is kept when its
// normal faces the viewpoint, n . (view - p) > 0: back-face culling, an approximation of
// visibility that ignores occlusion (a hand in front of the torso does not hide it). Candidates
// are drawn in rounds (each round a fresh seed) until `points` front-facing samples exist; the
// first `points` of them are kept, so they stay independent and area-uniform on the visible side.
PointSet sample_shape(const TriMesh& mesh, std::int64_t k, const PointCollectionOptions& o) {
  SampleSurfaceOptions so;
  so.normals = SampleNormals::kFace;
  so.seed = o.seed + static_cast<std::uint64_t>(k);
  PointSet out;
  if (!o.partial) {
    out = sample_surface(mesh, o.points, so);
  } else {
    detail::FamilyRng view_rng(detail::mix_seed(so.seed, 101));
    Eigen::Vector3d d(view_rng.normal(), view_rng.normal(), view_rng.normal());
    while (d.norm() < 1e-12) d = Eigen::Vector3d(view_rng.normal(), view_rng.normal(), 1.0);
    d.normalize();
    const Eigen::Vector3d lo = mesh.V.colwise().minCoeff().transpose();
    const Eigen::Vector3d hi = mesh.V.colwise().maxCoeff().transpose();
    const Eigen::Vector3d view = 0.5 * (lo + hi) + kViewDistance * (hi - lo).norm() * d;
    out.P.resize(o.points, 3);
    out.N.resize(o.points, 3);
    Index kept = 0;
    for (int round = 0; kept < o.points; ++round) {
      if (round == kMaxRounds) {
        throw InputError("make_point_collection: shape " + std::to_string(k) +
                         " shows too little surface towards its viewpoint for " +
                         std::to_string(o.points) + " points");
      }
      const Index missing = o.points - kept;
      const Index n = static_cast<Index>(std::ceil(kCandidateFactor * missing)) + 16;
      if (round > 0) so.seed = detail::mix_seed(o.seed + static_cast<std::uint64_t>(k), round);
      const PointSet c = sample_surface(mesh, n, so);
      for (Index i = 0; i < n && kept < o.points; ++i) {
        if (c.N.row(i).dot(view.transpose() - c.P.row(i)) > 0) {
          out.P.row(kept) = c.P.row(i);
          out.N.row(kept) = c.N.row(i);
          ++kept;
        }
      }
    }
  }
  if (o.noise > 0) {
    detail::FamilyRng noise_rng(detail::mix_seed(o.seed + static_cast<std::uint64_t>(k), 202));
    for (Index i = 0; i < out.P.rows(); ++i) {
      for (int a = 0; a < 3; ++a) out.P(i, a) += o.noise * noise_rng.normal();
    }
  }
  return out;
}

}  // namespace

ShapeCollection make_point_collection(const ShapeCollection& meshes,
                                      const PointCollectionOptions& options) {
  if (meshes.manifest.kind != CollectionKind::kMesh) {
    throw InputError("make_point_collection: collection '" + meshes.manifest.name +
                     "' holds points, expected meshes");
  }
  if (options.points < 1) {
    throw InputError("make_point_collection: points is " + std::to_string(options.points) +
                     ", expected >= 1");
  }
  if (!(options.noise >= 0) || !std::isfinite(options.noise)) {
    throw InputError("make_point_collection: noise is " + std::to_string(options.noise) +
                     ", expected a finite value >= 0");
  }
  const std::int64_t S = meshes.shapes.num_shapes;
  if (meshes.shapes.num_points != meshes.template_mesh.V.rows()) {
    throw InputError("make_point_collection: shapes have " +
                     std::to_string(meshes.shapes.num_points) + " vertices, the template " +
                     std::to_string(meshes.template_mesh.V.rows()));
  }

  ShapeCollection out;
  out.manifest = meshes.manifest;
  out.manifest.kind = CollectionKind::kPoints;
  out.manifest.attributes["points_from"] = meshes.manifest.name;
  out.manifest.attributes["points_seed"] = std::to_string(options.seed);
  std::ostringstream noise;
  noise << options.noise;
  out.manifest.attributes["points_noise"] = noise.str();
  out.manifest.attributes["points_partial"] =
      options.partial ? "front-facing side from a random viewpoint (no occlusion test)" : "false";
  out.params = meshes.params;
  out.split = meshes.split;
  out.shapes = ShapeStack(S, options.points);
  out.normals = ShapeStack(S, options.points);

  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(S));
#pragma omp parallel for schedule(dynamic)
  for (std::int64_t k = 0; k < S; ++k) {
    try {
      TriMesh mesh;
      mesh.F = meshes.template_mesh.F;
      mesh.V = meshes.shapes.shape(k).cast<double>();
      const PointSet p = sample_shape(mesh, k, options);
      out.shapes.shape(k) = p.P.cast<float>();
      // Normals come from the float32-rounded triangles in double; renormalize after rounding.
      out.normals.shape(k) = p.N.rowwise().normalized().cast<float>();
    } catch (...) {
      errors[static_cast<std::size_t>(k)] = std::current_exception();
    }
  }
  for (std::int64_t k = 0; k < S; ++k) {
    if (!errors[static_cast<std::size_t>(k)]) continue;
    try {
      std::rethrow_exception(errors[static_cast<std::size_t>(k)]);
    } catch (const InputError& e) {
      throw InputError("make_point_collection: shape " + std::to_string(k) + ": " + e.what());
    }
  }
  return out;
}

}  // namespace arapd::geometry
