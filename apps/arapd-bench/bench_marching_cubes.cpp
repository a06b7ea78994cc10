// Benchmarks of marching_cubes (family "marching_cubes") on the SDF of /work/shared/bench/peers.py
// case c: the min-union of 3 spheres and 2 capsules sampled on linspace(-1, 1, res)^3, float32,
// at 64^3, 128^3, 256^3 (quick: 32^3, 64^3), plus a batch of 16 grids of 64^3.
//
// max_abs_err: the largest |trilinear interpolation of the float32 grid at an output vertex - iso|,
// in double. Every vertex must lie on the iso-surface of the piecewise-trilinear field the grid
// defines (on a grid edge that interpolation is the linear one marching cubes inverts), so this
// measures the arithmetic of the kernel, independent of how fine the grid is. The note adds V, F,
// the distance of the vertices from the exact surface (max |SDF(v)|, the discretisation error,
// which skimage shares) and the peer timing from peers.py on this machine.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench.h"
#include "geometry/kernels/marching_cubes.h"
#include "gpu/backend.h"

namespace arapd::bench {
namespace {

using geometry::Index;
using geometry::ScalarGrid;

// The exact SDF of peers.py sdf_grid: min over spheres (centre, radius) and capsules (a, b, r).
double case_c_sdf(const Eigen::RowVector3d& p) {
  const std::array<std::pair<Eigen::RowVector3d, double>, 3> spheres = {{
      {Eigen::RowVector3d(0.0, 0.0, 0.0), 0.45},
      {Eigen::RowVector3d(0.45, 0.35, 0.1), 0.3},
      {Eigen::RowVector3d(-0.4, -0.3, 0.35), 0.25},
  }};
  struct Capsule {
    Eigen::RowVector3d a, b;
    double r;
  };
  const std::array<Capsule, 2> capsules = {{
      {Eigen::RowVector3d(-0.7, 0.5, -0.4), Eigen::RowVector3d(0.6, -0.6, -0.3), 0.12},
      {Eigen::RowVector3d(0.0, -0.7, 0.6), Eigen::RowVector3d(0.1, 0.7, -0.6), 0.09},
  }};
  double d = INFINITY;
  for (const auto& [c, r] : spheres) d = std::min(d, (p - c).norm() - r);
  for (const Capsule& c : capsules) {
    const Eigen::RowVector3d ab = c.b - c.a;
    const double h = std::clamp((p - c.a).dot(ab) / ab.dot(ab), 0.0, 1.0);
    d = std::min(d, (p - c.a - h * ab).norm() - c.r);
  }
  return d;
}

ScalarGrid case_c_grid(Index res) {
  ScalarGrid g(res, res, res,
               geometry::grid_box_from_corners(Eigen::RowVector3d::Constant(-1),
                                               Eigen::RowVector3d::Constant(1), res, res, res));
#pragma omp parallel for schedule(static)
  for (Index i = 0; i < res; ++i) {
    for (Index j = 0; j < res; ++j) {
      for (Index k = 0; k < res; ++k) {
        g.at(i, j, k) = static_cast<float>(case_c_sdf(g.position(i, j, k)));
      }
    }
  }
  return g;
}

// Trilinear interpolation of the grid at world position x (clamped to the grid).
double trilinear(const ScalarGrid& g, const Eigen::RowVector3d& x) {
  const Index n[3] = {g.nx, g.ny, g.nz};
  Index c[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    const double u = (x[a] - g.box.origin[a]) / g.box.spacing[a];
    c[a] = std::clamp<Index>(static_cast<Index>(std::floor(u)), 0, n[a] - 2);
    t[a] = u - c[a];
  }
  double v = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const int d[3] = {corner & 1, (corner >> 1) & 1, (corner >> 2) & 1};
    double w = 1;
    for (int a = 0; a < 3; ++a) w *= d[a] ? t[a] : 1 - t[a];
    v += w * g.at(c[0] + d[0], c[1] + d[1], c[2] + d[2]);
  }
  return v;
}

// skimage.measure.marching_cubes (lewiner) on the same grid, from peers.py on this machine: time
// and output counts (its ambiguous cubes are resolved by the asymptotic decider, so F can differ
// by a few triangles).
std::string peer_note(Index res) {
  switch (res) {
    case 64:
      return "; skimage lewiner V=8082 F=16160";
    case 128:
      return "; skimage lewiner 22 ms V=33134 F=66264 (target <= 11 ms)";
    case 256:
      return "; skimage lewiner 144-153 ms V=133446 F=266884 (target <= 72 ms)";
    default:
      return "";
  }
}

void bench_marching_cubes(Bench& bench) {
  const bool cpu = bench.backend_name() == "cpu";
  const bool cuda = bench.backend_name() == "cuda";
  const std::vector<Index> sizes = bench.quick() ? std::vector<Index>{32, 64}
                                   : cpu || cuda ? std::vector<Index>{64, 128, 256}
                                                 : std::vector<Index>{64, 128};
  for (Index res : sizes) {
    const ScalarGrid g = case_c_grid(res);
    geometry::TriMesh m;
    const double t =
        bench.time([&] { m = bench.backend().marching_cubes({g.view()}, 0.0f)[0]; }, 11);
    double err = 0, sdf_err = 0;
    for (Index v = 0; v < m.V.rows(); ++v) {
      err = std::max(err, std::abs(trilinear(g, m.V.row(v))));
      sdf_err = std::max(sdf_err, std::abs(case_c_sdf(m.V.row(v))));
    }
    char note[256];
    std::snprintf(note, sizeof(note), "V=%lld F=%lld; max|SDF(v)|=%.2g (h=%.3g)%s",
                  static_cast<long long>(m.V.rows()), static_cast<long long>(m.F.rows()), sdf_err,
                  g.box.spacing[0], peer_note(res).c_str());
    const std::string size = std::to_string(res) + "^3";
    bench.add("marching_cubes", size, t, static_cast<double>(g.values.size()), "voxels/s", err,
              note);
  }

  // Batched: many grids of one decoder call (the Stage III use), one grid per thread.
  const int S = bench.quick() ? 4 : 16;
  const Index res = bench.quick() ? 32 : 64;
  std::vector<ScalarGrid> grids(S, case_c_grid(res));
  std::vector<geometry::ScalarGridView> views;
  for (const ScalarGrid& g : grids) views.push_back(g.view());
  std::vector<geometry::TriMesh> meshes;
  const double t = bench.time([&] { meshes = bench.backend().marching_cubes(views, 0.0f); }, 7);
  double err = 0;
  for (int s = 0; s < S; ++s) {
    for (Index v = 0; v < meshes[s].V.rows(); ++v) {
      err = std::max(err, std::abs(trilinear(grids[s], meshes[s].V.row(v))));
    }
  }
  bench.add("marching_cubes_batch", std::to_string(S) + " x " + std::to_string(res) + "^3", t,
            static_cast<double>(S) * grids[0].values.size(), "voxels/s", err,
            "V=" + std::to_string(meshes[0].V.rows()) + " per grid");
}

}  // namespace

ARAPD_REGISTER_BENCH("marching_cubes", bench_marching_cubes);

}  // namespace arapd::bench
