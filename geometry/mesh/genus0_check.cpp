#include "geometry/mesh/genus0_check.h"

#include "geometry/mesh/surface_topology.h"

namespace arapd::geometry {

Genus0Check genus0_check(const MatrixX3i& F) {
  const SurfaceTopology topology = surface_topology(F);
  Genus0Check out;
  out.num_components = topology.components.count;
  ComponentTopology total;  // sums over components
  for (const ComponentTopology& c : topology.per_component) {
    total.num_vertices += c.num_vertices;
    total.num_edges += c.num_edges;
    total.num_faces += c.num_faces;
    total.num_degenerate_faces += c.num_degenerate_faces;
    total.num_boundary_edges += c.num_boundary_edges;
    total.num_non_manifold_edges += c.num_non_manifold_edges;
    total.num_misoriented_edges += c.num_misoriented_edges;
    total.num_non_manifold_vertices += c.num_non_manifold_vertices;
  }
  out.euler_characteristic = total.euler_characteristic();
  if (out.num_components == 1) out.genus = topology.per_component[0].genus();

  auto fail = [&](Genus0Failure f, Index count, const char* what) {
    out.failure = f;
    out.reason = std::to_string(count) + " " + what;
    return out;
  };
  if (total.num_faces == 0) return fail(Genus0Failure::kEmpty, 0, "triangles");
  if (total.num_degenerate_faces > 0) {
    return fail(Genus0Failure::kDegenerateFace, total.num_degenerate_faces,
                "triangles repeat a vertex index");
  }
  if (total.num_non_manifold_edges > 0) {
    return fail(Genus0Failure::kNonManifoldEdge, total.num_non_manifold_edges,
                "edges are shared by three or more triangles");
  }
  if (total.num_boundary_edges > 0) {
    return fail(Genus0Failure::kBoundary, total.num_boundary_edges,
                "boundary edges (in one triangle only): the surface is open");
  }
  if (total.num_misoriented_edges > 0) {
    return fail(Genus0Failure::kMisorientedEdge, total.num_misoriented_edges,
                "edges are run the same way by both of their triangles (inconsistent orientation)");
  }
  if (total.num_non_manifold_vertices > 0) {
    return fail(Genus0Failure::kNonManifoldVertex, total.num_non_manifold_vertices,
                "vertices join several fans of triangles (pinch points)");
  }
  if (out.num_components != 1) {
    return fail(Genus0Failure::kMultipleComponents, out.num_components,
                "connected components; expected 1");
  }
  if (out.euler_characteristic != 2) {
    out.failure = Genus0Failure::kWrongEulerCharacteristic;
    out.reason = "V - E + F = " + std::to_string(out.euler_characteristic) +
                 "; expected 2 (genus " + std::to_string(out.genus) + ")";
    return out;
  }
  out.ok = true;
  out.failure = Genus0Failure::kNone;
  return out;
}

}  // namespace arapd::geometry
