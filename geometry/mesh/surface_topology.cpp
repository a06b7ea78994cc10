#include "geometry/mesh/surface_topology.h"

#include <algorithm>
#include <array>
#include <numeric>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

// Number of connected components of the link of a vertex, given as edges between its
// neighbours; a manifold vertex has a single one (a cycle inside the surface, a path on its
// boundary).
int link_components(std::vector<std::array<Index, 2>>& link, std::vector<Index>& nodes,
                    std::vector<Index>& parent) {
  nodes.clear();
  for (const auto& e : link) nodes.insert(nodes.end(), {e[0], e[1]});
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  parent.resize(nodes.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](Index x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  int count = static_cast<int>(nodes.size());
  for (const auto& e : link) {
    const Index a =
        static_cast<Index>(std::lower_bound(nodes.begin(), nodes.end(), e[0]) - nodes.begin());
    const Index b =
        static_cast<Index>(std::lower_bound(nodes.begin(), nodes.end(), e[1]) - nodes.begin());
    const Index ra = find(a), rb = find(b);
    if (ra != rb) {
      parent[std::max(ra, rb)] = std::min(ra, rb);
      --count;
    }
  }
  return count;
}

}  // namespace

SurfaceTopology surface_topology(const MatrixX3i& F) {
  const Index nf = static_cast<Index>(F.rows());
  if (nf > 0 && F.minCoeff() < 0) {
    throw InputError("surface_topology: F holds a negative index (" + std::to_string(F.minCoeff()) +
                     "); expected indices >= 0");
  }
  const Index nv = nf > 0 ? F.maxCoeff() + 1 : 0;
  SurfaceTopology out;
  out.components = connected_components(F, nv, Connectivity::kSharedVertex);
  const std::vector<Index>& comp = out.components.face_component;
  out.per_component.assign(out.components.count, ComponentTopology{});
  auto& per = out.per_component;

  for (Index v = 0; v < nv; ++v) {
    if (out.components.vertex_component[v] >= 0)
      ++per[out.components.vertex_component[v]].num_vertices;
  }
  for (Index f = 0; f < nf; ++f) {
    ComponentTopology& t = per[comp[f]];
    ++t.num_faces;
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 2) == F(f, 0)) ++t.num_degenerate_faces;
  }

  // Edges: group half-edges by undirected edge; count uses and directions.
  std::vector<std::array<Index, 4>> half;  // (min, max, from == min ? 0 : 1, face)
  half.reserve(3 * static_cast<std::size_t>(nf));
  for (Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index a = F(f, c), b = F(f, (c + 1) % 3);
      if (a != b) half.push_back({std::min(a, b), std::max(a, b), a < b ? 0 : 1, f});
    }
  }
  std::sort(half.begin(), half.end());
  for (std::size_t k = 0; k < half.size();) {
    std::size_t m = k + 1;
    while (m < half.size() && half[m][0] == half[k][0] && half[m][1] == half[k][1]) ++m;
    ComponentTopology& t = per[comp[half[k][3]]];
    ++t.num_edges;
    const std::size_t uses = m - k;
    if (uses == 1) {
      ++t.num_boundary_edges;
    } else if (uses > 2) {
      ++t.num_non_manifold_edges;
    } else if (half[k][2] == half[k + 1][2]) {
      ++t.num_misoriented_edges;
    }
    k = m;
  }

  // Vertices: the link (opposite edges of the incident triangles) must be connected.
  std::vector<Index> offsets(nv + 1, 0), incident(3 * static_cast<std::size_t>(nf));
  for (Index f = 0; f < nf; ++f) {
    for (int c = 0; c < 3; ++c) ++offsets[F(f, c) + 1];
  }
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  {
    std::vector<Index> fill(offsets.begin(), offsets.end() - 1);
    for (Index f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) incident[fill[F(f, c)]++] = 3 * f + c;
    }
  }
  std::vector<std::array<Index, 2>> link;
  std::vector<Index> nodes, parent;
  for (Index v = 0; v < nv; ++v) {
    link.clear();
    for (Index x = offsets[v]; x < offsets[v + 1]; ++x) {
      const Index f = incident[x] / 3, c = incident[x] % 3;
      link.push_back({F(f, (c + 1) % 3), F(f, (c + 2) % 3)});
    }
    if (!link.empty() && link_components(link, nodes, parent) > 1) {
      ++per[out.components.vertex_component[v]].num_non_manifold_vertices;
    }
  }
  return out;
}

}  // namespace arapd::geometry
