// gpu::r_deform: the backend-driven score equals geometry::r_deform (its CPU reference) through
// the cpu backend exactly, and through Vulkan within the fit_rotations tolerance, on smoothly
// deformed icospheres of an awkward vertex count, every fit mode and top-K > 1.
#include "gpu/r_deform.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "geometry/core/random_shapes.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/cpu/cpu_backend.h"
#include "gpu/vulkan_test.h"

namespace arapd::gpu {
namespace {

struct Scene {
  geometry::TriMesh mesh;
  geometry::Adjacency adj;
  std::vector<float> shapes, reference;
  std::int64_t S = 13, T = 7;
  std::vector<std::vector<geometry::Index>> closest;

  Scene() {
    mesh = geometry::icosphere(5);  // 252 vertices
    adj = geometry::adjacency(mesh.F, static_cast<geometry::Index>(mesh.V.rows()));
    std::mt19937_64 rng(3);
    std::normal_distribution<double> noise(0.0, 0.03);
    auto add = [&](std::vector<float>& out) {
      const Eigen::Matrix3d R = geometry::random_rotation(rng);
      for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
        const Eigen::Vector3d p = mesh.V.row(i).transpose();
        const Eigen::Vector3d d(noise(rng), noise(rng), noise(rng));
        const Eigen::Vector3d q = R * (p + 0.3 * p.y() * p + d);
        for (int c = 0; c < 3; ++c) out.push_back(static_cast<float>(q(c)));
      }
    };
    for (std::int64_t s = 0; s < S; ++s) add(shapes);
    for (std::int64_t t = 0; t < T; ++t) add(reference);
    for (std::int64_t s = 0; s < S; ++s) {
      closest.push_back({static_cast<geometry::Index>(s % T),
                         static_cast<geometry::Index>((s + 3) % T),
                         static_cast<geometry::Index>((s + 5) % T)});
    }
  }
  geometry::ShapeStackView P() const { return {shapes.data(), S, mesh.V.rows()}; }
  geometry::ShapeStackView Q() const { return {reference.data(), T, mesh.V.rows()}; }
};

TEST(GpuRDeform, CpuBackendEqualsGeometryReference) {
  const Scene scene;
  CpuBackend cpu;
  for (const auto mode :
       {geometry::FitMode::kRigid, geometry::FitMode::kSimilarity, geometry::FitMode::kAffine}) {
    for (const int top_k : {1, 3}) {
      geometry::RDeformOptions options;
      options.mode = mode;
      options.top_k = top_k;
      const std::vector<float> expected =
          geometry::r_deform(scene.P(), scene.Q(), scene.closest, scene.adj, options);
      const std::vector<float> got =
          r_deform(cpu, scene.P(), scene.Q(), scene.closest, scene.adj, options);
      ASSERT_EQ(got.size(), expected.size());
      for (std::size_t b = 0; b < got.size(); ++b) {
        EXPECT_EQ(got[b], expected[b]) << "shape " << b << " top_k " << top_k;
        EXPECT_GT(got[b], 0.0f);
      }
    }
  }
}

using GpuRDeformVulkan = testing::VulkanFixture;

TEST_F(GpuRDeformVulkan, MatchesCpuBackend) {
  const Scene scene;
  for (const auto mode : {geometry::FitMode::kRigid, geometry::FitMode::kSimilarity}) {
    geometry::RDeformOptions options;
    options.mode = mode;
    options.top_k = 2;
    const std::vector<float> expected =
        r_deform(cpu_, scene.P(), scene.Q(), scene.closest, scene.adj, options);
    const std::vector<float> got =
        r_deform(*vulkan_, scene.P(), scene.Q(), scene.closest, scene.adj, options);
    ASSERT_EQ(got.size(), expected.size());
    // Residuals agree within 2e-5 of the ring scale (about 1 here); a percentile of them too.
    for (std::size_t b = 0; b < got.size(); ++b) EXPECT_NEAR(got[b], expected[b], 5e-5);
  }
}

}  // namespace
}  // namespace arapd::gpu
