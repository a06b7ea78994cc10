#pragma once
// The marching_cubes op of the vulkan backend: sign masks (shaders/marching_cubes_signs.comp),
// edge and cube counts in one pass (shaders/marching_cubes.comp), exclusive prefix scans on the
// device (the scan op, gpu/vulkan/scan_op.h), vertices and triangles at their scanned indices;
// all grids of a call in batches of two submissions each. F identical to the cpu backend, V
// within 1e-5 spacing (t in float32 on the device, mapped through the box in double on the
// host; geometry/kernels/marching_cubes.h).

#include <cstddef>
#include <cstdint>
#include <vector>

#include <vulkan/vulkan_raii.hpp>

#include "geometry/core/scalar_grid.h"
#include "geometry/core/types.h"
#include "gpu/vulkan/scan_op.h"
#include "gpu/vulkan/vulkan_backend_options.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"

namespace arapd::gpu {

struct MarchingCubesPush;

class MarchingCubesOp {
 public:
  // Builds the pipelines. context, pool and options must outlive the op.
  MarchingCubesOp(VulkanContext& context, BufferPool& pool, const VulkanBackendOptions& options);

  // meshes[s] = {value = iso} of grids[s]; the grids and iso are checked by the caller
  // (check_mc_grid in gpu/argument_checks.h), the samples here (an InputError names the first
  // non-finite one).
  std::vector<geometry::TriMesh> run(const std::vector<geometry::ScalarGridView>& grids, float iso);

 private:
  // The validated grids[batch[b]] (each with >= 2 samples per axis, within the limits checked by
  // run) into meshes[batch[b]].
  void run_batch(const std::vector<geometry::ScalarGridView>& grids,
                 const std::vector<std::size_t>& batch, float iso,
                 std::vector<geometry::TriMesh>& meshes);
  // Records one marching_cubes.comp pass over push.num_grids grids of at most max_items items
  // each, then a barrier.
  void record_pass(const vk::raii::CommandBuffer& cmd, MarchingCubesPush push,
                   std::int64_t max_items) const;

  VulkanContext& context_;
  BufferPool& pool_;
  const VulkanBackendOptions& options_;
  ComputePipeline generate_;  // marching_cubes.comp (count and generate passes)
  ComputePipeline signs_;     // marching_cubes_signs.comp
  ScanOp scan_;
};

}  // namespace arapd::gpu
