#include "geometry/mesh/icosphere.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {

TriMesh icosphere(int frequency) {
  if (frequency < 1) throw InputError("icosphere: frequency " + std::to_string(frequency) + " < 1");
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  const std::array<Eigen::Vector3d, 12> base = {
      Eigen::Vector3d(-1, t, 0),  Eigen::Vector3d(1, t, 0),   Eigen::Vector3d(-1, -t, 0),
      Eigen::Vector3d(1, -t, 0),  Eigen::Vector3d(0, -1, t),  Eigen::Vector3d(0, 1, t),
      Eigen::Vector3d(0, -1, -t), Eigen::Vector3d(0, 1, -t),  Eigen::Vector3d(t, 0, -1),
      Eigen::Vector3d(t, 0, 1),   Eigen::Vector3d(-t, 0, -1), Eigen::Vector3d(-t, 0, 1)};
  const std::array<std::array<int, 3>, 20> faces = {
      {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
       {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
       {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}}};
  const int n = frequency;
  // A lattice point on an icosahedron edge or corner is shared by several faces; key it by the
  // sorted base corners it interpolates and its integer weights so shared points weld exactly.
  using Key = std::tuple<int, int, int, int, int, int>;
  std::map<Key, Index> index_of;
  std::vector<Eigen::Vector3d> verts;
  auto vertex = [&](const std::array<int, 3>& corner, int a, int b) -> Index {
    // weights (n - a - b, a, b) on corners (0, 1, 2); drop zero weights, sort by corner id
    std::array<std::pair<int, int>, 3> w = {
        {{corner[0], n - a - b}, {corner[1], a}, {corner[2], b}}};
    std::vector<std::pair<int, int>> kept;
    for (const auto& cw : w) {
      if (cw.second != 0) kept.push_back(cw);
    }
    std::sort(kept.begin(), kept.end());
    const int m = static_cast<int>(kept.size());
    kept.resize(3, {-1, 0});
    const Key key{kept[0].first,  kept[0].second, kept[1].first,
                  kept[1].second, kept[2].first,  kept[2].second};
    auto it = index_of.find(key);
    if (it != index_of.end()) return it->second;
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (int k = 0; k < m; ++k) p += kept[k].second * base[kept[k].first].normalized();
    const Index id = static_cast<Index>(verts.size());
    verts.push_back(p.normalized());
    index_of.emplace(key, id);
    return id;
  };
  std::vector<std::array<Index, 3>> tris;
  for (const auto& corner : faces) {
    for (int a = 0; a < n; ++a) {
      for (int b = 0; a + b < n; ++b) {
        tris.push_back({vertex(corner, a, b), vertex(corner, a + 1, b), vertex(corner, a, b + 1)});
        if (a + b < n - 1) {
          tris.push_back(
              {vertex(corner, a + 1, b), vertex(corner, a + 1, b + 1), vertex(corner, a, b + 1)});
        }
      }
    }
  }
  TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (std::size_t i = 0; i < verts.size(); ++i) mesh.V.row(i) = verts[i].transpose();
  mesh.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t f = 0; f < tris.size(); ++f) mesh.F.row(f) << tris[f][0], tris[f][1], tris[f][2];
  return mesh;
}

}  // namespace arapd::geometry
