#include "geometry/body/body_surface.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/core/scalar_grid.h"
#include "geometry/kernels/marching_cubes.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/connected_components.h"
#include "geometry/mesh/decimate.h"
#include "geometry/mesh/genus0_check.h"

namespace arapd::geometry {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Weights below this fraction (after normalisation) are dropped, so a limb far from a joint
// carries no numerically invisible influence of it.
constexpr double kMinWeight = 1e-4;
// Automatic grid: marching cubes should give about this many times the target vertex count.
constexpr double kOversampling = 4.0;
// Automatic grid: at most this many samples along the longest axis.
constexpr Index kMaxAutoResolution = 640;

// One primitive of the implicit union: a tapered capsule (round cone) or an ellipsoid.
struct Shape {
  bool is_ellipsoid = false;
  Index joint = 0;  // joint whose LBS transform moves it
  // Capsule: segment a -> b, radii r1 at a and r2 at b. Ellipsoid: centre a, semi_axes.
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double r1 = 0, r2 = 0;
  Eigen::Vector3d semi_axes = Eigen::Vector3d::Ones();
  // Capsule precomputation: unit axis u, length L, sin and tan of the half-opening angle.
  Eigen::Vector3d u = Eigen::Vector3d::UnitX();
  double length = 0, sin_alpha = 0, tan_alpha = 0;
  // Axis-aligned bounding box.
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
};

Shape make_capsule(Index joint, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r1,
                   double r2) {
  Shape s;
  s.joint = joint;
  s.a = a;
  s.b = b;
  s.r1 = r1;
  s.r2 = r2;
  s.length = (b - a).norm();
  if (s.length > 0) {
    s.u = (b - a) / s.length;
    s.sin_alpha = (r1 - r2) / s.length;
    if (std::abs(s.sin_alpha) < 1) {
      s.tan_alpha = s.sin_alpha / std::sqrt(1 - s.sin_alpha * s.sin_alpha);
    }
  }
  s.lo = (a.array() - r1).min(b.array() - r2).matrix();
  s.hi = (a.array() + r1).max(b.array() + r2).matrix();
  return s;
}

Shape make_ellipsoid(Index joint, const Eigen::Vector3d& center, const Eigen::Vector3d& semi_axes) {
  Shape s;
  s.is_ellipsoid = true;
  s.joint = joint;
  s.a = center;
  s.semi_axes = semi_axes;
  s.lo = center - semi_axes;
  s.hi = center + semi_axes;
  return s;
}

// Distance-like field of a round cone: f(p) = min over s in [0, L] of |p - c(s)| - r(s), the
// exact signed distance outside the union of balls B(c(s), r(s)) (and negative inside). With y
// the axial and x the radial coordinate of p, f is convex in s, and df/ds = 0 where
// (y - s) = x tan(alpha), sin(alpha) = (r1 - r2) / L; clamping that s to [0, L] gives the minimum.
// When |r1 - r2| >= L one end ball contains the other and f is monotone in s.
double capsule_sdf(const Shape& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ap = p - s.a;
  if (s.length <= 0) return ap.norm() - std::max(s.r1, s.r2);
  const double y = ap.dot(s.u);
  const double x = std::sqrt(std::max(ap.squaredNorm() - y * y, 0.0));
  double t;
  if (s.sin_alpha >= 1) {
    t = 0;
  } else if (s.sin_alpha <= -1) {
    t = s.length;
  } else {
    t = std::clamp(y - x * s.tan_alpha, 0.0, s.length);
  }
  const double radius = s.r1 + (s.r2 - s.r1) * (t / s.length);
  return std::sqrt(x * x + (y - t) * (y - t)) - radius;
}

// Ellipsoid distance bound k0 (k0 - 1) / k1 with k0 = |q / r|, k1 = |q / r^2| (Quilez): exact on
// the surface with unit gradient there, so the smooth union blends it like a true distance.
double ellipsoid_sdf(const Shape& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - s.a;
  const double k0 = q.cwiseQuotient(s.semi_axes).norm();
  const double k1 = q.cwiseQuotient(s.semi_axes.cwiseProduct(s.semi_axes)).norm();
  if (k1 <= 0) return -s.semi_axes.minCoeff();
  return k0 * (k0 - 1) / k1;
}

double shape_sdf(const Shape& s, const Eigen::Vector3d& p) {
  return s.is_ellipsoid ? ellipsoid_sdf(s, p) : capsule_sdf(s, p);
}

// Quadratic polynomial smooth minimum (Quilez): equals min(a, b) when |a - b| >= k and rounds
// the crease within k, subtracting at most k / 4.
double smooth_min(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - 0.25 * k * h * h;
}

// Distance from p to the box [lo, hi] (0 inside).
double box_distance(const Shape& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = (s.lo - p).cwiseMax(p - s.hi).cwiseMax(0.0);
  return d.norm();
}

// The smooth union folded over the shapes in order. A shape whose bounding box is at least
// value + k away leaves smooth_min unchanged (its distance is at least the box distance), so it
// is skipped: the result is the same as evaluating it.
double union_sdf(const std::vector<Shape>& shapes, double k, const Eigen::Vector3d& p) {
  double value = std::numeric_limits<double>::infinity();
  for (const Shape& s : shapes) {
    const double bound = box_distance(s, p);
    if (bound > 0 && bound >= value + k) continue;
    value = smooth_min(value, shape_sdf(s, p), k);
  }
  return value;
}

std::vector<Eigen::Vector3d> rest_positions(const Skeleton& skeleton) {
  const Index n = skeleton.num_joints();
  std::vector<Eigen::Vector3d> position(static_cast<std::size_t>(n));
  for (Index j = 0; j < n; ++j) {
    const Joint& joint = skeleton.joints[j];
    if (joint.parent >= j || joint.parent < -1) {
      throw InputError("body_surface: joint " + std::to_string(j) + " ('" + joint.name +
                       "') has parent " + std::to_string(joint.parent) +
                       "; expected -1 or a joint before it (parents first)");
    }
    if (!joint.offset.allFinite()) {
      throw InputError("body_surface: joint " + std::to_string(j) + " ('" + joint.name +
                       "') has a non-finite offset");
    }
    position[j] = joint.parent < 0 ? joint.offset : position[joint.parent] + joint.offset;
  }
  return position;
}

void check_radius(double r, const std::string& what) {
  if (!std::isfinite(r) || r < 0) {
    throw InputError("body_surface: " + what + " must be finite and >= 0, got " +
                     std::to_string(r));
  }
}

std::vector<Shape> build_shapes(const Skeleton& skeleton, const BodySurfaceOptions& options) {
  const Index n = skeleton.num_joints();
  const std::vector<Eigen::Vector3d> position = rest_positions(skeleton);
  if (!options.bones.empty() && static_cast<Index>(options.bones.size()) != n) {
    throw InputError("body_surface: options.bones has " + std::to_string(options.bones.size()) +
                     " entries; expected 0 or one per joint (" + std::to_string(n) + ")");
  }
  double extent = 0;
  if (n > 0) {
    Eigen::Vector3d lo = position[0], hi = position[0];
    for (const Eigen::Vector3d& p : position) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    extent = (hi - lo).maxCoeff();
  }
  std::vector<Shape> shapes;
  for (Index j = 0; j < n; ++j) {
    const Index p = skeleton.joints[j].parent;
    if (p < 0) continue;
    double r1, r2;
    if (options.bones.empty()) {
      r1 = r2 = std::max(0.12 * (position[j] - position[p]).norm(), 0.02 * extent);
    } else {
      r1 = options.bones[j].radius_start;
      r2 = options.bones[j].radius_end;
      check_radius(r1, "bones[" + std::to_string(j) + "].radius_start");
      check_radius(r2, "bones[" + std::to_string(j) + "].radius_end");
    }
    if (r1 <= 0 && r2 <= 0) continue;
    // Bone p -> j moves with joint p (see the header).
    shapes.push_back(make_capsule(p, position[p], position[j], r1, r2));
  }
  for (std::size_t e = 0; e < options.ellipsoids.size(); ++e) {
    const BodyEllipsoid& el = options.ellipsoids[e];
    const std::string name = "ellipsoids[" + std::to_string(e) + "]";
    if (el.joint < 0 || el.joint >= n) {
      throw InputError("body_surface: " + name + " names joint " + std::to_string(el.joint) +
                       " outside [0, " + std::to_string(n) + ")");
    }
    if (!el.center.allFinite())
      throw InputError("body_surface: " + name + " has a non-finite centre");
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(el.semi_axes[a]) || el.semi_axes[a] <= 0) {
        throw InputError("body_surface: " + name + " needs finite semi-axes > 0");
      }
    }
    shapes.push_back(make_ellipsoid(el.joint, position[el.joint] + el.center, el.semi_axes));
  }
  if (shapes.empty()) {
    throw InputError(
        "body_surface: nothing to mesh (no bone with a positive radius, no ellipsoid)");
  }
  return shapes;
}

// Smallest positive radius (ellipsoids: smallest semi-axis): the thinnest feature to resolve.
double smallest_radius(const std::vector<Shape>& shapes) {
  double r = std::numeric_limits<double>::infinity();
  for (const Shape& s : shapes) {
    if (s.is_ellipsoid) {
      r = std::min(r, s.semi_axes.minCoeff());
    } else {
      if (s.r1 > 0) r = std::min(r, s.r1);
      if (s.r2 > 0) r = std::min(r, s.r2);
    }
  }
  return r;
}

// Upper bound of the union's area: capsules as cone frusta plus their two end spheres' halves,
// ellipsoids by Thomsen's formula.
double area_bound(const std::vector<Shape>& shapes) {
  double area = 0;
  for (const Shape& s : shapes) {
    if (s.is_ellipsoid) {
      const double p = 1.6075;
      const Eigen::Vector3d& r = s.semi_axes;
      area +=
          4 * kPi *
          std::pow(
              (std::pow(r[0] * r[1], p) + std::pow(r[0] * r[2], p) + std::pow(r[1] * r[2], p)) / 3,
              1 / p);
    } else {
      const double slant = std::hypot(s.length, s.r1 - s.r2);
      area += kPi * (s.r1 + s.r2) * slant + 2 * kPi * (s.r1 * s.r1 + s.r2 * s.r2);
    }
  }
  return area;
}

// Samples the union on a grid around all shapes (margin k + 2 cells, so the surface stays
// inside and marching cubes closes it).
ScalarGrid sample_union(const std::vector<Shape>& shapes, double k,
                        const BodySurfaceOptions& options) {
  Eigen::Vector3d lo = shapes[0].lo, hi = shapes[0].hi;
  for (const Shape& s : shapes) {
    lo = lo.cwiseMin(s.lo);
    hi = hi.cwiseMax(s.hi);
  }
  const double longest = (hi - lo).maxCoeff() + 2 * k;
  double h;
  if (options.grid_resolution > 0) {
    if (options.grid_resolution < 8) {
      throw InputError("body_surface: grid_resolution must be 0 (automatic) or >= 8, got " +
                       std::to_string(options.grid_resolution));
    }
    h = longest / static_cast<double>(options.grid_resolution - 5);
  } else {
    // Marching cubes gives about 1.5 vertices per h^2 of surface (the crossed grid edges).
    const double h_count =
        std::sqrt(1.5 * area_bound(shapes) / (kOversampling * options.target_vertices));
    h = std::min(smallest_radius(shapes) / 3, h_count);
    h = std::max(h, longest / static_cast<double>(kMaxAutoResolution - 5));
  }
  const Eigen::Vector3d origin = (lo.array() - (k + 2 * h)).matrix();
  Index count[3];
  for (int a = 0; a < 3; ++a) {
    count[a] = static_cast<Index>(std::ceil((hi[a] - lo[a] + 2 * k) / h)) + 5;
  }
  GridBox box;
  box.origin = origin.transpose();
  box.spacing.setConstant(h);
  ScalarGrid grid(count[0], count[1], count[2], box);
  // A sample exactly on the iso-value would give coincident vertices; move it outside by a
  // negligible 1e-3 cells.
  const float nudge = static_cast<float>(1e-3 * h);
#pragma omp parallel for schedule(dynamic, 1)
  for (Index i = 0; i < count[0]; ++i) {
    for (Index j = 0; j < count[1]; ++j) {
      for (Index l = 0; l < count[2]; ++l) {
        const Eigen::Vector3d p = grid.position(i, j, l).transpose();
        float v = static_cast<float>(union_sdf(shapes, k, p));
        if (v == 0.0f) v = nudge;
        grid.at(i, j, l) = v;
      }
    }
  }
  return grid;
}

// The component of `mesh` with the most triangles (first on ties), vertices compacted in order.
// Throws when the others hold more than 1% of the triangles: the shapes do not form one body.
TriMesh largest_component(const TriMesh& mesh) {
  const Index n = static_cast<Index>(mesh.V.rows());
  if (mesh.F.rows() == 0) {
    throw InputError(
        "body_surface: marching cubes found no surface (shapes thinner than the grid?)");
  }
  const ConnectedComponents cc = connected_components(mesh.F, n);
  std::vector<Index> faces_in(static_cast<std::size_t>(cc.count), 0);
  for (const Index c : cc.face_component) ++faces_in[c];
  const Index best =
      static_cast<Index>(std::max_element(faces_in.begin(), faces_in.end()) - faces_in.begin());
  const Index others = static_cast<Index>(mesh.F.rows()) - faces_in[best];
  if (others > mesh.F.rows() / 100) {
    throw InputError("body_surface: the union of shapes falls into " + std::to_string(cc.count) +
                     " separate surfaces (" + std::to_string(others) + " of " +
                     std::to_string(mesh.F.rows()) +
                     " triangles outside the largest): bones or ellipsoids do not touch");
  }
  std::vector<Index> new_index(static_cast<std::size_t>(n), -1);
  Index nv = 0;
  for (Index v = 0; v < n; ++v) {
    if (cc.vertex_component[v] == best) new_index[v] = nv++;
  }
  TriMesh out;
  out.V.resize(nv, 3);
  for (Index v = 0; v < n; ++v) {
    if (new_index[v] >= 0) out.V.row(new_index[v]) = mesh.V.row(v);
  }
  out.F.resize(faces_in[best], 3);
  Index nf = 0;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    if (cc.face_component[f] != best) continue;
    for (int c = 0; c < 3; ++c) out.F(nf, c) = new_index[mesh.F(f, c)];
    ++nf;
  }
  return out;
}

void require_genus0(const TriMesh& mesh, const char* stage) {
  const Genus0Check check = genus0_check(mesh.F);
  if (!check.ok) {
    throw InputError(std::string("body_surface: the ") + stage +
                     " is not one closed genus-0 surface: " + check.reason +
                     " (radii too thin for the grid? raise grid_resolution or the radii)");
  }
}

// Skinning weights (see the header): raw Gaussian weights of the distances to each shape on the
// dense marching-cubes mesh `dense`, smoothed over its 1-ring, then for the vertices `kept` (the
// decimated mesh's, as input indices) summed per joint, the 4 largest kept and renormalised.
SkinningWeights skinning_weights(const TriMesh& dense, const std::vector<Index>& kept,
                                 const std::vector<Shape>& shapes,
                                 const BodySurfaceOptions& options) {
  const Index nv = static_cast<Index>(dense.V.rows());
  const Index ns = static_cast<Index>(shapes.size());
  std::vector<double> sigma(static_cast<std::size_t>(ns));
  for (Index s = 0; s < ns; ++s) {
    const Shape& shape = shapes[s];
    const double radius = shape.is_ellipsoid ? shape.semi_axes.mean() : 0.5 * (shape.r1 + shape.r2);
    sigma[s] = options.weight_falloff * radius;
  }
  // W: nv by ns raw weights. Relative to the nearest shape, so no vertex underflows to all zeros.
  RowMatrixXd W(nv, ns);
#pragma omp parallel for schedule(static)
  for (Index i = 0; i < nv; ++i) {
    const Eigen::Vector3d p = dense.V.row(i).transpose();
    double d_min = std::numeric_limits<double>::infinity();
    for (Index s = 0; s < ns; ++s) {
      W(i, s) = std::max(shape_sdf(shapes[s], p), 0.0);
      d_min = std::min(d_min, W(i, s));
    }
    for (Index s = 0; s < ns; ++s) {
      const double z = (W(i, s) - d_min) / sigma[s];
      W(i, s) = std::exp(-z * z);
    }
  }
  // w <- w - lambda D^-1 L w (umbrella smoothing with the graph Laplacian L = D - A).
  const Adjacency adj = adjacency(dense.F, nv);
  const double lambda = options.smoothing_step;
  RowMatrixXd next(nv, ns);
  for (int it = 0; it < options.smoothing_iterations; ++it) {
#pragma omp parallel for schedule(static)
    for (Index i = 0; i < nv; ++i) {
      if (adj.degree(i) == 0) {
        next.row(i) = W.row(i);
        continue;
      }
      next.row(i) = (1 - lambda) * W.row(i);
      const double c = lambda / adj.degree(i);
      for (const Index* j = adj.begin(i); j != adj.end(i); ++j) next.row(i) += c * W.row(*j);
    }
    std::swap(W, next);
  }

  const Index nk = static_cast<Index>(kept.size());
  SkinningWeights weights;
  weights.joint.resize(nk, 4);
  weights.weight.resize(nk, 4);
#pragma omp parallel for schedule(static)
  for (Index k = 0; k < nk; ++k) {
    const Index i = kept[k];
    std::vector<std::pair<double, Index>> per_joint;  // (weight, joint)
    for (Index s = 0; s < ns; ++s) {
      const Index j = shapes[s].joint;
      auto it = std::find_if(per_joint.begin(), per_joint.end(),
                             [j](const std::pair<double, Index>& e) { return e.second == j; });
      if (it == per_joint.end()) {
        per_joint.emplace_back(W(i, s), j);
      } else {
        it->first += W(i, s);
      }
    }
    // Largest first, lower joint index on ties: deterministic.
    std::sort(per_joint.begin(), per_joint.end(), [](const auto& x, const auto& y) {
      return x.first != y.first ? x.first > y.first : x.second < y.second;
    });
    const std::size_t keep = std::min<std::size_t>(4, per_joint.size());
    double total = 0;
    for (std::size_t s = 0; s < keep; ++s) total += per_joint[s].first;
    double kept_total = 0;
    for (std::size_t s = 0; s < keep; ++s) {
      if (per_joint[s].first < kMinWeight * total) per_joint[s].first = 0;
      kept_total += per_joint[s].first;
    }
    for (int s = 0; s < 4; ++s) {
      const bool used = static_cast<std::size_t>(s) < keep && per_joint[s].first > 0;
      weights.joint(k, s) = used ? per_joint[s].second : per_joint[0].second;
      weights.weight(k, s) = used ? per_joint[s].first / kept_total : 0.0;
    }
  }
  return weights;
}

}  // namespace

BodySurface body_surface(const Skeleton& skeleton, const BodySurfaceOptions& options) {
  if (options.target_vertices < 4) {
    throw InputError("body_surface: target_vertices must be >= 4, got " +
                     std::to_string(options.target_vertices));
  }
  if (!(options.smoothing_step > 0 && options.smoothing_step <= 1) ||
      options.smoothing_iterations < 0) {
    throw InputError(
        "body_surface: smoothing_step must be in (0, 1] and smoothing_iterations >= 0");
  }
  if (!std::isfinite(options.blend_radius) || options.blend_radius < 0) {
    throw InputError("body_surface: blend_radius must be finite and >= 0");
  }
  if (!std::isfinite(options.weight_falloff) || options.weight_falloff <= 0) {
    throw InputError("body_surface: weight_falloff must be finite and > 0");
  }
  const std::vector<Shape> shapes = build_shapes(skeleton, options);
  const double k = options.blend_radius > 0 ? options.blend_radius : 0.5 * smallest_radius(shapes);

  const ScalarGrid grid = sample_union(shapes, k, options);
  TriMesh surface = largest_component(marching_cubes(grid, 0.0f));
  require_genus0(surface, "marching-cubes surface");
  if (surface.V.rows() < options.target_vertices) {
    throw InputError("body_surface: marching cubes gave " + std::to_string(surface.V.rows()) +
                     " vertices, fewer than target_vertices = " +
                     std::to_string(options.target_vertices) + "; raise grid_resolution");
  }
  DecimateOptions decimate_options;
  decimate_options.compute_upsampling = false;
  Decimation decimation = decimate(surface, options.target_vertices, decimate_options);
  BodySurface body;
  body.mesh = std::move(decimation.mesh);
  require_genus0(body.mesh, "decimated surface");
  body.weights = skinning_weights(surface, decimation.kept, shapes, options);
  return body;
}

}  // namespace arapd::geometry
