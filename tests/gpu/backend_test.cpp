// gpu/backend.h, gpu/make_backend.h and gpu/cpu/cpu_backend.h: choosing a backend by kind, and
// the cpu backend giving exactly what geometry/ gives.

#include "gpu/backend.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/kernels/marching_cubes.h"
#include "geometry/kernels/percentile.h"
#include "geometry/mesh/icosphere.h"
#include "gpu/cpu/cpu_backend.h"
#include "gpu/list_cuda_devices.h"
#include "gpu/list_vulkan_devices.h"
#include "gpu/make_backend.h"

namespace arapd::gpu {
namespace {

TEST(BackendKind, ParsesTheFourNames) {
  EXPECT_EQ(parse_backend_kind("cpu"), BackendKind::kCpu);
  EXPECT_EQ(parse_backend_kind("vulkan"), BackendKind::kVulkan);
  EXPECT_EQ(parse_backend_kind("cuda"), BackendKind::kCuda);
  EXPECT_EQ(parse_backend_kind("auto"), BackendKind::kAuto);
  for (BackendKind k :
       {BackendKind::kCpu, BackendKind::kVulkan, BackendKind::kCuda, BackendKind::kAuto}) {
    EXPECT_EQ(parse_backend_kind(backend_kind_name(k)), k);
  }
}

TEST(BackendKind, RejectsOtherNamesListingTheChoices) {
  for (const char* bad : {"", "CPU", "CUDA", "vulkan ", "gpu"}) {
    try {
      parse_backend_kind(bad);
      FAIL() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(std::string("'") + bad + "'"), std::string::npos) << what;
      EXPECT_NE(what.find("cpu, vulkan, cuda or auto"), std::string::npos) << what;
    }
  }
}

TEST(MakeBackend, CpuIsNamedAndSaysWhy) {
  const auto backend = make_backend(BackendKind::kCpu);
  EXPECT_EQ(backend->name(), "cpu");
  EXPECT_NE(backend->device_name().find("host CPU"), std::string::npos);
  EXPECT_NE(backend->selection_message().find("cpu"), std::string::npos);
  EXPECT_EQ(backend->device_allocations(), 0);
}

// What auto must pick, from the devices listed: a CUDA device whose backend can be made, else a
// usable discrete or integrated Vulkan GPU, else cpu (lavapipe does not count).
TEST(MakeBackend, AutoPrefersARealGpuElseCpu) {
  const char* forced = std::getenv("ARAPD_VK_DEVICE");
  if (forced != nullptr && *forced != '\0') GTEST_SKIP() << "ARAPD_VK_DEVICE is set";
  const bool cuda_listed = !list_cuda_devices().empty();
  bool cuda = false;
  if (cuda_listed) {
    try {
      cuda = make_backend(BackendKind::kCuda) != nullptr;
    } catch (const std::runtime_error&) {
    }
  }
  bool gpu = false;
  for (const auto& d : list_vulkan_devices()) {
    gpu = gpu || (d.usable && (d.type == "discrete" || d.type == "integrated"));
  }
  const auto backend = make_backend(BackendKind::kAuto);
  const std::string& message = backend->selection_message();
  std::printf("[ auto     ] %s\n", message.c_str());
  EXPECT_EQ(backend->name(), cuda ? "cuda" : gpu ? "vulkan" : "cpu");
  EXPECT_NE(message.find("auto"), std::string::npos);
  if (cuda_listed && !cuda) {
    EXPECT_NE(message.find("CUDA skipped"), std::string::npos) << message;
  }
}

// The branch the environment implies: where list_vulkan_devices lists a usable device the backend
// is made; where it lists none, make_backend throws, saying "no usable Vulkan device" where it
// found devices (none usable) and "has no Vulkan" in builds without Vulkan.
TEST(MakeBackend, VulkanWorksExactlyWhereAUsableDeviceIsListed) {
  const char* forced = std::getenv("ARAPD_VK_DEVICE");
  if (forced != nullptr && *forced != '\0') GTEST_SKIP() << "ARAPD_VK_DEVICE is set";
  const std::vector<VulkanDeviceInfo> devices = list_vulkan_devices();
  bool usable = false;
  for (const auto& d : devices) usable = usable || d.usable;
  if (usable) {
    const auto backend = make_backend(BackendKind::kVulkan);
    EXPECT_EQ(backend->name(), "vulkan");
    std::printf("[ vulkan   ] %s\n", backend->selection_message().c_str());
    return;
  }
  try {
    make_backend(BackendKind::kVulkan);
    FAIL() << "made a vulkan backend where list_vulkan_devices lists no usable device";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
#if ARAPD_WITH_VULKAN
    if (!devices.empty()) {
      EXPECT_NE(what.find("no usable Vulkan device"), std::string::npos) << what;
    }
#else
    EXPECT_NE(what.find("has no Vulkan"), std::string::npos) << what;
#endif
    std::printf("[ vulkan   ] %s\n", what.c_str());
  }
}

// Random rows with ties and the special values.
std::vector<float> awkward_values(std::int64_t rows, std::int64_t cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-5.0f, 5.0f);
  std::uniform_int_distribution<int> pick(0, 19);
  const float specials[] = {std::numeric_limits<float>::infinity(),
                            -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::quiet_NaN(),
                            0.0f,
                            -0.0f,
                            1.0f};
  std::vector<float> v(static_cast<std::size_t>(rows * cols));
  for (float& x : v) {
    const int c = pick(rng);
    x = c < 6 ? specials[c] : (c < 10 ? std::round(u(rng)) : u(rng));
  }
  return v;
}

TEST(CpuBackend, PercentileIsGeometryPercentile) {
  CpuBackend cpu;
  for (std::int64_t rows : {1, 7, 1000}) {
    for (std::int64_t cols : {1, 7, 1001}) {
      const auto v = awkward_values(rows, cols, 17 * rows + cols);
      for (double p : {0.0, 50.0, 80.0, 100.0}) {
        std::vector<float> a(rows), b(rows);
        cpu.percentile(v.data(), rows, cols, p, a.data());
        geometry::percentile(v.data(), rows, cols, p, b.data());
        EXPECT_EQ(std::memcmp(a.data(), b.data(), rows * sizeof(float)), 0)
            << rows << " x " << cols << " p " << p;
      }
    }
  }
}

TEST(CpuBackend, OtherKernelsAreGeometrys) {
  CpuBackend cpu;
  // Rotation fits between an icosphere and a scaled copy.
  const geometry::TriMesh sphere = geometry::icosphere(2);
  const geometry::Adjacency adj = geometry::adjacency(sphere.F, sphere.V.rows());
  const geometry::MatrixX3f P = sphere.V.cast<float>();
  const geometry::MatrixX3f Q = (1.5 * sphere.V).cast<float>();
  const geometry::ShapeStackView Pv{P.data(), 1, P.rows()}, Qv{Q.data(), 1, Q.rows()};
  const std::size_t n = static_cast<std::size_t>(P.rows());
  std::vector<float> maps_a(n * 9), maps_b(n * 9), res_a(n), res_b(n);
  cpu.fit_rotations(Pv, Qv, {0}, adj, {}, maps_a.data(), res_a.data());
  geometry::fit_rotations(Pv, Qv, {0}, adj, {}, maps_b.data(), res_b.data());
  EXPECT_EQ(maps_a, maps_b);
  EXPECT_EQ(res_a, res_b);

  // Marching cubes of a small sphere.
  geometry::ScalarGrid grid(9, 10, 11);
  for (int i = 0; i < grid.nx; ++i)
    for (int j = 0; j < grid.ny; ++j)
      for (int k = 0; k < grid.nz; ++k)
        grid.at(i, j, k) = static_cast<float>(std::hypot(i - 4.2, j - 4.7, k - 5.1) - 3.3);
  const std::vector<geometry::ScalarGridView> grids = {grid.view()};
  const auto meshes_a = cpu.marching_cubes(grids, 0.0f);
  const auto meshes_b = geometry::marching_cubes(grids, 0.0f);
  ASSERT_EQ(meshes_a.size(), 1u);
  EXPECT_GT(meshes_a[0].F.rows(), 0);
  EXPECT_TRUE(meshes_a[0].V == meshes_b[0].V);
  EXPECT_TRUE(meshes_a[0].F == meshes_b[0].F);

  // Chamfer/Hausdorff, pairs and all pairs.
  const auto pairs_a = cpu.chamfer_hausdorff(Pv, Qv, {{0, 0}});
  const auto pairs_b = geometry::chamfer_hausdorff(Pv, Qv, {{0, 0}});
  ASSERT_EQ(pairs_a.size(), 1u);
  EXPECT_EQ(pairs_a[0].chamfer, pairs_b[0].chamfer);
  EXPECT_EQ(pairs_a[0].hausdorff, pairs_b[0].hausdorff);
  EXPECT_GT(pairs_a[0].hausdorff, 0.4);
  const auto cost_a = cpu.chamfer_hausdorff(Pv, Qv, geometry::ChamferMeasure::kChamferSquared);
  const auto cost_b =
      geometry::chamfer_hausdorff(Pv, Qv, geometry::ChamferMeasure::kChamferSquared);
  EXPECT_TRUE(cost_a == cost_b);
}

}  // namespace
}  // namespace arapd::gpu
