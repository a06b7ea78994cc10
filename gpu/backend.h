#pragma once
// The kernel backend interface (DESIGN.md section 3): the four batched float32 kernel families
// of the method, with one implementation per compute target. A backend is chosen once, from a
// closed enum (`--gpu-backend cpu|vulkan|cuda|auto`), and passed down to whatever runs kernels.
//
// Every method takes the arguments of its CPU reference in geometry/ (same shapes, units and
// conventions; see geometry/kernels/percentile.h, fit_rotations.h, marching_cubes.h,
// chamfer_hausdorff.h) and gives the same result within the tolerance documented there.
// Per-backend status (issues 6 and 7):
//   cpu     all four kernels (forwards to geometry/).
//   vulkan  all four kernels (gpu/vulkan/vulkan_backend.h): percentile bit-exact with the cpu
//   backend,
//           chamfer_hausdorff (uniform grids on CPU-type devices, tiled brute force on GPUs;
//           float32 distances reduced on the host in double), fit_rotations (rigid,
//           similarity, affine; residuals within 2e-5 l_i of the cpu backend) and
//           marching_cubes (F identical to the cpu backend, V within 1e-5 spacing: the
//           interpolation parameter t is float32 on the device; prefix scans on the device).
//   cuda    all four kernels as CUDA C++ (gpu/cuda/cuda_backend.h; built where nvcc is found, runs
//           on an NVIDIA GPU): percentile bit-exact, marching_cubes F and V identical,
//           fit_rotations and chamfer_hausdorff within the vulkan bounds; device-pointer entry
//           points for LibTorch CUDA tensors.
// A backend object is not thread-safe: one caller at a time.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "geometry/core/scalar_grid.h"
#include "geometry/core/types.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/mesh/adjacency.h"

namespace arapd::gpu {

enum class BackendKind {
  kCpu,     // geometry/ on the host's OpenMP threads
  kVulkan,  // Vulkan compute (device picked as in vulkan_context.h; ARAPD_VK_DEVICE forces one)
  kCuda,    // CUDA kernels on an NVIDIA GPU (ARAPD_CUDA_DEVICE=<n> picks one; default 0)
  kAuto,    // a CUDA device if there is one, else Vulkan on a discrete or integrated GPU, else cpu
};

// "cpu" | "vulkan" | "cuda" | "auto" -> BackendKind; anything else throws std::invalid_argument
// naming the text and the choices.
BackendKind parse_backend_kind(const std::string& name);
// Inverse of parse_backend_kind.
const char* backend_kind_name(BackendKind kind);

class Backend {
 public:
  virtual ~Backend() = default;
  Backend() = default;
  Backend(const Backend&) = delete;
  Backend& operator=(const Backend&) = delete;

  // "cpu", "vulkan" or "cuda".
  virtual std::string name() const = 0;
  // What runs the kernels, e.g. "host CPU" or the Vulkan device name and type.
  virtual std::string device_name() const = 0;
  // How make_backend arrived at this backend (which kind was asked for, which device was
  // picked and why); make_backend fills it in.
  const std::string& selection_message() const { return selection_message_; }
  void set_selection_message(std::string message) { selection_message_ = std::move(message); }
  // Device buffer allocations made so far (0 for backends without device memory). Repeated
  // calls with the same sizes must not raise it; tests check that.
  virtual std::int64_t device_allocations() const { return 0; }

  // Per-row nearest-rank percentile; see geometry/kernels/percentile.h for the exact definition
  // (k = max(1, ceil(p n / 100)), order -inf < finite < +inf < NaN, -0 before +0).
  // values: rows by cols float32, row-major; p in [0, 100]; out: rows floats.
  virtual void percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                          float* out) = 0;

  // Batched per-vertex map fits and residuals r_i; see geometry/kernels/fit_rotations.h.
  virtual void fit_rotations(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                             const std::vector<geometry::Index>& pairs,
                             const geometry::Adjacency& adjacency,
                             const geometry::FitRotationsOptions& options, float* maps,
                             float* residuals) = 0;

  // Batched marching cubes: meshes[s] extracts {value = iso} of grids[s]; see
  // geometry/kernels/marching_cubes.h (welded, ordered and oriented as documented there).
  virtual std::vector<geometry::TriMesh> marching_cubes(
      const std::vector<geometry::ScalarGridView>& grids, float iso) = 0;

  // Chamfer/Hausdorff of shape pairs[k].a of A against shape pairs[k].b of B; see
  // geometry/kernels/chamfer_hausdorff.h.
  virtual std::vector<geometry::ChamferHausdorff> chamfer_hausdorff(
      const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
      const std::vector<geometry::ShapePair>& pairs) = 0;
  // All pairs: the S_a by S_b matrix of `measure` (the cost matrix of d_W).
  virtual geometry::RowMatrixXd chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                  const geometry::ShapeStackView& B,
                                                  geometry::ChamferMeasure measure) = 0;

 private:
  std::string selection_message_;
};

// One Vulkan physical device as the loader reports it.
struct VulkanDeviceInfo {
  int index = 0;  // position in vkEnumeratePhysicalDevices order (what ARAPD_VK_DEVICE=<n> means)
  std::string
      name;  // VkPhysicalDeviceProperties::deviceName, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string type;     // "discrete", "integrated", "virtual", "cpu" or "other"
  bool usable = false;  // Vulkan >= 1.1 with a compute queue family
};

// The Vulkan devices present; empty when the build has no Vulkan, the loader or an ICD is
// missing, or no device exists. Never throws.
std::vector<VulkanDeviceInfo> list_vulkan_devices();

// One CUDA device as the runtime reports it.
struct CudaDeviceInfo {
  int index = 0;                  // CUDA device index (what ARAPD_CUDA_DEVICE=<n> means)
  std::string name;               // cudaDeviceProp::name, e.g. "NVIDIA H100 80GB HBM3"
  int major = 0;                  // compute capability, e.g. 9 ...
  int minor = 0;                  // ... 0 for sm_90
  std::int64_t memory_bytes = 0;  // total global memory
};

// The CUDA devices present; empty when the build has no CUDA, no driver is loaded or no device
// exists, and then *why (when given) says which. Never throws.
std::vector<CudaDeviceInfo> list_cuda_devices(std::string* why = nullptr);

// Makes the backend of `kind`. kVulkan throws std::runtime_error when the build has no Vulkan or
// no usable Vulkan device exists (the message says what was looked for and what was found);
// kCuda throws std::runtime_error "no usable CUDA device (<reason>)" when the build has no CUDA,
// no driver or device is there, or the kernels were not built for the device's architecture;
// kAuto never fails for lack of a GPU: ARAPD_VK_DEVICE forces Vulkan; else a usable CUDA device
// is taken; else Vulkan on a discrete or integrated GPU; else cpu (a cpu-type Vulkan device such
// as lavapipe does not count). selection_message() says what was picked and why.
std::unique_ptr<Backend> make_backend(BackendKind kind);

}  // namespace arapd::gpu
