// Meshing a code (issue 18): the decoder's initial sphere comes out as one closed component of
// genus 0 with the area of that sphere, through the coarse-to-fine grid (far fewer decoder
// evaluations than the dense grid) and the cpu backend; a code whose surface does not cross
// zero in the box is reported as an empty mesh.
#include "learn/implicit/implicit_mesh.h"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "gpu/make_backend.h"

namespace arapd::learn {
namespace {

double area(const geometry::TriMesh& m) {
  double a = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::RowVector3d u = m.V.row(m.F(f, 1)) - m.V.row(m.F(f, 0));
    const Eigen::RowVector3d v = m.V.row(m.F(f, 2)) - m.V.row(m.F(f, 0));
    a += 0.5 * u.cross(v).norm();
  }
  return a;
}

TEST(ImplicitMesh, InitialSphereIsOneClosedGenusZeroComponent) {
  torch::manual_seed(1);
  ImplicitDecoderOptions o;
  o.latent_dim = 6;
  o.width = 256;
  o.layers = 4;
  o.skip = 2;
  o.init_radius = 0.5;
  ImplicitDecoder decoder(o);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  ImplicitMeshOptions mesh_options;
  mesh_options.grid.coarse = 9;
  mesh_options.grid.levels = 3;  // 65^3
  const ImplicitMesh m = mesh_implicit(decoder, torch::randn({6}), *backend, mesh_options);
  ASSERT_FALSE(m.empty);
  EXPECT_EQ(m.components, 1);
  EXPECT_TRUE(m.closed);
  ASSERT_EQ(m.genus.size(), 1u);
  EXPECT_EQ(m.genus[0], 0);
  EXPECT_TRUE(m.is_sphere_like());
  EXPECT_EQ(m.dense_samples, 65 * 65 * 65);
  EXPECT_LT(m.evaluations, m.dense_samples / 3);
  // Geometric initialization is a sphere of about init_radius (a finite network: within 25%).
  const double r = std::sqrt(area(m.mesh) / (4 * std::acos(-1.0)));
  EXPECT_NEAR(r, 0.5, 0.125) << "area radius " << r;
}

TEST(ImplicitMesh, NoCrossingInTheBoxIsAnEmptyMesh) {
  torch::manual_seed(2);
  ImplicitDecoderOptions o;
  o.latent_dim = 3;
  o.width = 64;
  o.layers = 2;
  o.skip = 0;
  o.init_radius = 5.0;  // the box [-1, 1]^3 lies inside the initial sphere: g < 0 throughout
  ImplicitDecoder decoder(o);
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  ImplicitMeshOptions mesh_options;
  mesh_options.grid.coarse = 5;
  mesh_options.grid.levels = 2;
  const ImplicitMesh m = mesh_implicit(decoder, torch::zeros({3}), *backend, mesh_options);
  EXPECT_TRUE(m.empty);
  EXPECT_EQ(m.mesh.F.rows(), 0);
  EXPECT_EQ(m.components, 0);
  EXPECT_FALSE(m.is_sphere_like());
}

}  // namespace
}  // namespace arapd::learn
