#pragma once
// The kernel backend interface (DESIGN.md section 3): the four batched float32 kernel families
// of the method, with one implementation per compute target. A backend is chosen once, from a
// closed enum (`--gpu-backend cpu|vulkan|cuda|auto`), and passed down to whatever runs kernels.
//
// Every method takes the arguments of its CPU reference in geometry/ (same shapes, units and
// conventions; see geometry/kernels/percentile.h, fit_rotations.h, marching_cubes.h,
// chamfer_hausdorff.h) and gives the same result within the tolerance documented there.
// A backend object is not thread-safe: one caller at a time. make_backend (gpu/make_backend.h)
// makes one of a kind; list_vulkan_devices and list_cuda_devices (gpu/list_vulkan_devices.h,
// gpu/list_cuda_devices.h) say what devices there are.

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

}  // namespace arapd::gpu
