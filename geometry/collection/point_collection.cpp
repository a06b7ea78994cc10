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

// Samples of one shape: sample_surface(seed + k) as they come, or partial view j from a
// direction drawn from the shape's seed (view 0 as before views existed); then the noise.
PointSet sample_shape(const TriMesh& mesh, std::int64_t k, int j, const PointCollectionOptions& o,
                      Eigen::Vector3d* direction) {
  const std::uint64_t base = o.seed + static_cast<std::uint64_t>(k);
  const std::uint64_t seed = j == 0 ? base : detail::mix_seed(base, 1000 + j);
  PointSet out;
  if (!o.partial) {
    SampleSurfaceOptions so;
    so.normals = SampleNormals::kFace;
    so.seed = seed;
    out = sample_surface(mesh, o.points, so);
    direction->setZero();
  } else {
    *direction = random_view_direction(detail::mix_seed(seed, 101));
    out = sample_partial_view(mesh, *direction, o.points, seed);
  }
  if (o.noise > 0) add_point_noise(out.P, o.noise, detail::mix_seed(seed, 202));
  return out;
}

}  // namespace

Eigen::Vector3d random_view_direction(std::uint64_t seed) {
  detail::FamilyRng rng(seed);
  Eigen::Vector3d d(rng.normal(), rng.normal(), rng.normal());
  while (d.norm() < 1e-12) d = Eigen::Vector3d(rng.normal(), rng.normal(), 1.0);
  return d.normalized();
}

PointSet sample_partial_view(const TriMesh& mesh, const Eigen::Vector3d& direction, Index points,
                             std::uint64_t seed) {
  if (points < 1)
    throw InputError("sample_partial_view: points is " + std::to_string(points) +
                     ", expected >= 1");
  if (!(std::abs(direction.norm() - 1.0) < 1e-6))
    throw InputError("sample_partial_view: the view direction is not a unit vector");
  SampleSurfaceOptions so;
  so.normals = SampleNormals::kFace;
  so.seed = seed;
  const Eigen::Vector3d lo = mesh.V.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = mesh.V.colwise().maxCoeff().transpose();
  const Eigen::Vector3d view = 0.5 * (lo + hi) + kViewDistance * (hi - lo).norm() * direction;
  PointSet out;
  out.P.resize(points, 3);
  out.N.resize(points, 3);
  Index kept = 0;
  for (int round = 0; kept < points; ++round) {
    if (round == kMaxRounds) {
      throw InputError("the shape shows too little surface towards its viewpoint for " +
                       std::to_string(points) + " points");
    }
    const Index missing = points - kept;
    const Index n = static_cast<Index>(std::ceil(kCandidateFactor * missing)) + 16;
    if (round > 0) so.seed = detail::mix_seed(seed, round);
    const PointSet c = sample_surface(mesh, n, so);
    for (Index i = 0; i < n && kept < points; ++i) {
      if (c.N.row(i).dot(view.transpose() - c.P.row(i)) > 0) {
        out.P.row(kept) = c.P.row(i);
        out.N.row(kept) = c.N.row(i);
        ++kept;
      }
    }
  }
  return out;
}

void add_point_noise(MatrixX3d& points, double noise, std::uint64_t seed) {
  detail::FamilyRng rng(seed);
  for (Index i = 0; i < points.rows(); ++i) {
    for (int a = 0; a < 3; ++a) points(i, a) += noise * rng.normal();
  }
}

ShapeCollection make_point_collection(const ShapeCollection& meshes,
                                      const PointCollectionOptions& options,
                                      MatrixX3d* view_directions) {
  if (meshes.manifest.kind != CollectionKind::kMesh) {
    throw InputError("make_point_collection: collection '" + meshes.manifest.name +
                     "' holds points, expected meshes");
  }
  if (options.points < 1) {
    throw InputError("make_point_collection: points is " + std::to_string(options.points) +
                     ", expected >= 1");
  }
  if (options.views < 1 || (options.views > 1 && !options.partial)) {
    throw InputError("make_point_collection: views is " + std::to_string(options.views) +
                     ", expected 1, or more with partial views");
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
  const std::int64_t V = options.views;
  if (V > 1) out.manifest.attributes["points_views"] = std::to_string(V);
  // Cloud k * V + j is view j of shape k: names, params and the split follow the shapes.
  if (V == 1) {
    out.params = meshes.params;
    out.split = meshes.split;
  } else {
    if (meshes.params.rows() > 0) {
      out.params.resize(S * V, meshes.params.cols());
      for (std::int64_t r = 0; r < S * V; ++r) out.params.row(r) = meshes.params.row(r / V);
    }
    out.split = meshes.split;
    for (auto* part : {&out.split.train, &out.split.test}) {
      std::vector<std::int64_t> clouds;
      for (std::int64_t k : *part)
        for (std::int64_t j = 0; j < V; ++j) clouds.push_back(k * V + j);
      *part = std::move(clouds);
    }
    out.manifest.shape_names.clear();
    for (std::int64_t r = 0; r < S * V; ++r) {
      const std::int64_t k = r / V;
      const std::string shape = meshes.manifest.shape_names.empty()
                                    ? "shape " + std::to_string(k)
                                    : meshes.manifest.shape_names[static_cast<std::size_t>(k)];
      out.manifest.shape_names.push_back(shape + " view " + std::to_string(r % V));
    }
  }
  out.shapes = ShapeStack(S * V, options.points);
  out.normals = ShapeStack(S * V, options.points);
  MatrixX3d directions = MatrixX3d::Zero(S * V, 3);

  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(S * V));
#pragma omp parallel for schedule(dynamic)
  for (std::int64_t r = 0; r < S * V; ++r) {
    try {
      TriMesh mesh;
      mesh.F = meshes.template_mesh.F;
      mesh.V = meshes.shapes.shape(r / V).cast<double>();
      Eigen::Vector3d direction;
      const PointSet p = sample_shape(mesh, r / V, static_cast<int>(r % V), options, &direction);
      out.shapes.shape(r) = p.P.cast<float>();
      // Normals come from the float32-rounded triangles in double; renormalize after rounding.
      out.normals.shape(r) = p.N.rowwise().normalized().cast<float>();
      directions.row(r) = direction.transpose();
    } catch (...) {
      errors[static_cast<std::size_t>(r)] = std::current_exception();
    }
  }
  for (std::int64_t r = 0; r < S * V; ++r) {
    if (!errors[static_cast<std::size_t>(r)]) continue;
    try {
      std::rethrow_exception(errors[static_cast<std::size_t>(r)]);
    } catch (const InputError& e) {
      throw InputError("make_point_collection: shape " + std::to_string(r / V) +
                       (V > 1 ? ", view " + std::to_string(r % V) : std::string()) + ": " +
                       e.what());
    }
  }
  if (view_directions) *view_directions = std::move(directions);
  return out;
}

}  // namespace arapd::geometry
