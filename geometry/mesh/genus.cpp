#include "geometry/mesh/genus.h"

#include "geometry/mesh/surface_topology.h"

namespace arapd::geometry {

std::vector<Index> genus(const MatrixX3i& F) {
  const SurfaceTopology topology = surface_topology(F);
  std::vector<Index> g;
  g.reserve(topology.per_component.size());
  for (const ComponentTopology& c : topology.per_component) g.push_back(c.genus());
  return g;
}

}  // namespace arapd::geometry
