#include "learn/conditional/views.h"

#include "geometry/collection/point_collection.h"

namespace arapd::learn {
namespace {

// SplitMix64's finalizer: well-spread seeds from structured inputs.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

PartialView make_partial_view(const geometry::MatrixX3d& V, const geometry::MatrixX3i& F,
                              std::int64_t shape_index, int view, const ConditionalConfig& config,
                              std::uint64_t run_seed, ViewStream stream) {
  const std::uint64_t seed = mix(
      mix(mix(run_seed) ^ static_cast<std::uint64_t>(stream)) ^
      mix(static_cast<std::uint64_t>(shape_index) * 0x10001ULL + static_cast<std::uint64_t>(view)));
  geometry::TriMesh mesh;
  mesh.V = V;
  mesh.F = F;
  PartialView out;
  out.direction = geometry::random_view_direction(mix(seed ^ 1));
  geometry::PointSet p =
      geometry::sample_partial_view(mesh, out.direction, config.view_points, mix(seed ^ 2));
  if (config.view_noise > 0) geometry::add_point_noise(p.P, config.view_noise, mix(seed ^ 3));
  out.points = std::move(p.P);
  return out;
}

}  // namespace arapd::learn
