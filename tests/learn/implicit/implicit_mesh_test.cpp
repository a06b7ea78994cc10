// Meshing a code (issue 18): the decoder's initial sphere comes out as one closed component of
// genus 0 with the area of that sphere, through the coarse-to-fine grid (far fewer decoder
// evaluations than the dense grid) and the cpu backend; a code whose surface does not cross
// zero in the box is reported as an empty mesh; a floater beside the surface is removed when
// asked (min_component_fraction).
#include "learn/implicit/implicit_mesh.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geometry/mesh/surface_area.h"
#include "gpu/make_backend.h"

namespace arapd::learn {
namespace {

double area(const geometry::TriMesh& m) {
  return geometry::surface_area(m.V, m.F);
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

TEST(ImplicitMesh, SmallComponentsAreDroppedWhenAsked) {
  // A decoder fitted to the distance function of a sphere of radius 0.5 and a floater of radius
  // 0.15 beside it: two components, the floater removed under min_component_fraction.
  torch::manual_seed(3);
  ImplicitDecoderOptions o;
  o.latent_dim = 2;
  o.width = 64;
  o.layers = 3;
  o.skip = 0;
  o.init_radius = 0.5;
  ImplicitDecoder decoder(o);
  torch::optim::Adam adam(decoder->parameters(), torch::optim::AdamOptions(3e-3));
  const torch::Tensor z = torch::zeros({1, 2});
  const torch::Tensor floater = torch::tensor({0.75f, 0.0f, 0.0f});
  for (int step = 0; step < 1000; ++step) {
    // Half the points uniform in the box, half around the floater (a small target otherwise).
    const torch::Tensor x = torch::cat(
        {torch::rand({1, 512, 3}) * 2 - 1, floater + 0.2 * torch::randn({1, 512, 3})}, 1);
    const torch::Tensor sdf = torch::minimum(x.norm(2, 2) - 0.5, (x - floater).norm(2, 2) - 0.15);
    const torch::Tensor loss = (decoder->forward(x, z) - sdf).square().mean();
    adam.zero_grad();
    loss.backward();
    adam.step();
  }
  const auto backend = gpu::make_backend(gpu::BackendKind::kCpu);
  ImplicitMeshOptions mesh_options;
  mesh_options.grid.coarse = 9;
  mesh_options.grid.levels = 3;  // 65^3
  const ImplicitMesh both = mesh_implicit(decoder, z[0], *backend, mesh_options);
  ASSERT_EQ(both.components, 2) << "area " << area(both.mesh);
  EXPECT_EQ(both.dropped_components, 0);
  EXPECT_FALSE(both.is_sphere_like());

  mesh_options.min_component_fraction = 0.2;  // the floater's area is ~9% of the sphere's
  const ImplicitMesh one = mesh_implicit(decoder, z[0], *backend, mesh_options);
  EXPECT_TRUE(one.is_sphere_like());
  EXPECT_EQ(one.dropped_components, 1);
  EXPECT_NEAR(one.dropped_area, 4 * std::acos(-1.0) * 0.15 * 0.15, 0.08);
  EXPECT_NEAR(area(one.mesh) + one.dropped_area, area(both.mesh), 1e-9);
  EXPECT_LT(one.mesh.V.rows(), both.mesh.V.rows());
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
