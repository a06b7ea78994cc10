#pragma once
// The options of the vulkan backend (gpu/vulkan/vulkan_backend.h), read by its ops
// (gpu/vulkan/*_op.h). Free of Vulkan types.

#include <cstdint>

namespace arapd::gpu {

// How chamfer_hausdorff finds nearest neighbours on the device.
enum class ChamferMethod {
  kAuto,        // kGrid on a CPU-type device (lavapipe), kBruteForce on a GPU
  kBruteForce,  // shaders/chamfer_hausdorff.comp: every query against every target point
  kGrid,        // shaders/chamfer_grid.comp: uniform grids built on the host (gpu/point_grid.h)
};

struct VulkanBackendOptions {
  // Upper bound on rows per percentile dispatch; 0 = as many as maxComputeWorkGroupCount[0] and
  // maxStorageBufferRange allow. Tests set it small to exercise the chunking.
  std::int64_t max_rows_per_dispatch = 0;
  // Upper bound on texels (16 bytes) of the percentile input view, which bounds rows per
  // dispatch too; 0 = maxTexelBufferElements. Tests set it small.
  std::int64_t max_percentile_texels = 0;
  // Let percentile, and marching_cubes for a single grid with nz % 4 == 0, read the caller's
  // array in place where the device can import host memory as device-local memory
  // (VK_EXT_external_memory_host: lavapipe), instead of copying it into a staging buffer. Tests
  // turn it off to cover the staging path on such devices.
  bool import_host_memory = true;
  // Upper bound on directed chamfer_hausdorff jobs (one set against another; two per pair) per
  // dispatch; 0 = as many as maxComputeWorkGroupCount[0] and maxStorageBufferRange allow.
  std::int64_t max_chamfer_jobs_per_dispatch = 0;
  // Brute force was the design's choice for real GPUs (unmeasured there so far); on lavapipe
  // the grid is 10x+ faster at 2048 points and up (docs/benchmarks.md). Both give the float32
  // minimum of the same squared distances.
  ChamferMethod chamfer_method = ChamferMethod::kAuto;
  // Upper bound on texels of the grid method's points and cells views (all grids of a call;
  // beyond it chamfer_hausdorff throws InputError naming the sizes); 0 = maxTexelBufferElements.
  // Tests set it small.
  std::int64_t max_chamfer_texels = 0;
  // Upper bound on (pair, vertex) items per fit_rotations dispatch; 0 = as many as
  // maxComputeWorkGroupCount[0] and maxStorageBufferRange allow. Tests set it small.
  std::int64_t max_fit_items_per_dispatch = 0;
  // Upper bound on texels of a fit_rotations points view (P shapes and their Q shapes are
  // grouped by pairs to fit); 0 = maxTexelBufferElements. Tests set it small.
  std::int64_t max_fit_texels = 0;
  // Upper bound on marching_cubes workgroups per grid in a pass, and per scan dispatch (their
  // invocations stride over the rest); 0 = as the device limits and the per-device default
  // allow. Tests set it small to exercise the striding.
  std::int64_t max_marching_cubes_groups_per_dispatch = 0;
  // Upper bound on the texels of a marching_cubes texel view (a batch's samples as rgba32f, its
  // work words as r32ui); 0 = maxTexelBufferElements. Tests set it small to split batches.
  std::int64_t max_marching_cubes_texels = 0;
};

}  // namespace arapd::gpu
