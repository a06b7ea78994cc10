#include "gpu/vulkan_backend.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "geometry/error.h"
#include "gpu/vulkan_buffer.h"
#include "gpu/vulkan_context.h"
#include "gpu/vulkan_pipeline.h"
#include "shaders/percentile_spv.h"

namespace arapd::gpu {
namespace {

// Host mirror of the push-constant block of shaders/percentile.comp.
struct PercentilePush {
  std::uint32_t cols;  // values per row
  std::uint32_t rank;  // 0-based rank to select
  std::uint32_t rows;  // rows (workgroups) in this dispatch
  std::uint32_t pad;
};
static_assert(sizeof(PercentilePush) == 16,
              "must match the push_constant block of percentile.comp");

constexpr std::uint32_t kPercentileGroup = 256;  // local_size_x of percentile.comp
// Rows per submission are also capped by bytes, so a huge input does not ask for a staging and a
// device buffer of maxStorageBufferRange each (up to 4 GiB on desktop GPUs).
constexpr std::int64_t kMaxChunkBytes = std::int64_t{256} << 20;

[[noreturn]] void not_implemented(const char* kernel) {
  throw std::runtime_error(std::string(kernel) +
                           ": not implemented on the Vulkan backend yet (issue 6)");
}

// Transfer writes -> shader reads, or shader writes -> transfer reads, on the whole device.
void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                    vk::AccessFlags src, vk::PipelineStageFlags dst_stage, vk::AccessFlags dst) {
  const vk::MemoryBarrier barrier(src, dst);
  cmd.pipelineBarrier(src_stage, dst_stage, {}, barrier, {}, {});
}

}  // namespace

struct VulkanBackend::Impl {
  VulkanBackendOptions options;
  VulkanContext context;
  BufferPool pool{context};
  ComputePipeline percentile{context, shaders::kPercentileSpv, 2, sizeof(PercentilePush)};

  explicit Impl(const VulkanBackendOptions& o) : options(o) {
    if (context.limits().maxComputeWorkGroupSize[0] < kPercentileGroup ||
        context.limits().maxComputeWorkGroupInvocations < kPercentileGroup) {
      throw std::runtime_error("vulkan: " + context.info().name + " cannot run workgroups of " +
                               std::to_string(kPercentileGroup) + " invocations");
    }
  }
};

VulkanBackend::VulkanBackend(const VulkanBackendOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}

VulkanBackend::~VulkanBackend() = default;

std::string VulkanBackend::device_name() const {
  return impl_->context.info().name + " (Vulkan, " + impl_->context.info().type + ")";
}

std::string VulkanBackend::selection_reason() const {
  return impl_->context.selection_reason();
}

std::int64_t VulkanBackend::device_allocations() const {
  return impl_->pool.allocations();
}

void VulkanBackend::percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                               float* out) {
  // Argument checks and the rank: exactly as geometry/percentile.cpp, so both backends agree
  // on errors and on k.
  if (!(p >= 0.0 && p <= 100.0)) {
    throw geometry::InputError("percentile: p = " + std::to_string(p) + ", expected [0, 100]");
  }
  if (rows <= 0) return;
  if (cols < 1) {
    throw geometry::InputError("percentile: rows have " + std::to_string(cols) +
                               " values, expected at least 1");
  }
  const double exact = p * static_cast<double>(cols) / 100.0;
  std::int64_t k = static_cast<std::int64_t>(std::ceil(exact - 1e-9 * std::max(1.0, exact)));
  k = std::clamp<std::int64_t>(k, 1, cols);

  const vk::PhysicalDeviceLimits& limits = impl_->context.limits();
  const std::int64_t row_bytes = cols * static_cast<std::int64_t>(sizeof(float));
  const std::int64_t range = limits.maxStorageBufferRange;
  if (row_bytes > range) {
    throw geometry::InputError("percentile: a row of " + std::to_string(cols) +
                               " values exceeds the device's maxStorageBufferRange of " +
                               std::to_string(range) + " bytes on the Vulkan backend");
  }
  std::int64_t chunk =
      std::min<std::int64_t>({rows, limits.maxComputeWorkGroupCount[0], range / row_bytes,
                              std::max<std::int64_t>(1, kMaxChunkBytes / row_bytes)});
  if (impl_->options.max_rows_per_dispatch > 0) {
    chunk = std::min(chunk, impl_->options.max_rows_per_dispatch);
  }

  const vk::DeviceSize in_bytes = static_cast<vk::DeviceSize>(chunk * row_bytes);
  const vk::DeviceSize out_bytes = static_cast<vk::DeviceSize>(chunk) * sizeof(float);
  BufferPool& pool = impl_->pool;
  BufferPool::Lease upload = pool.acquire(in_bytes, MemoryKind::kUpload);
  BufferPool::Lease device_in = pool.acquire(in_bytes, MemoryKind::kDevice);
  BufferPool::Lease device_out = pool.acquire(out_bytes, MemoryKind::kDevice);
  BufferPool::Lease readback = pool.acquire(out_bytes, MemoryKind::kReadback);
  impl_->percentile.bind({{&*device_in, in_bytes}, {&*device_out, out_bytes}});

  for (std::int64_t first = 0; first < rows; first += chunk) {
    const std::int64_t n = std::min(chunk, rows - first);
    const vk::DeviceSize n_in = static_cast<vk::DeviceSize>(n * row_bytes);
    const vk::DeviceSize n_out = static_cast<vk::DeviceSize>(n) * sizeof(float);
    std::memcpy(upload->mapped, values + first * cols, n_in);
    const PercentilePush push{static_cast<std::uint32_t>(cols), static_cast<std::uint32_t>(k - 1),
                              static_cast<std::uint32_t>(n), 0u};
    impl_->context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      cmd.copyBuffer(*upload->buffer, *device_in->buffer, vk::BufferCopy(0, 0, n_in));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      impl_->percentile.record(cmd, push, static_cast<std::uint32_t>(n));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader,
                     vk::AccessFlagBits::eShaderWrite, vk::PipelineStageFlagBits::eTransfer,
                     vk::AccessFlagBits::eTransferRead);
      cmd.copyBuffer(*device_out->buffer, *readback->buffer, vk::BufferCopy(0, 0, n_out));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    });
    std::memcpy(out + first, readback->mapped, n_out);
  }
}

void VulkanBackend::fit_rotations(const geometry::ShapeStackView&, const geometry::ShapeStackView&,
                                  const std::vector<geometry::Index>&, const geometry::Adjacency&,
                                  const geometry::FitRotationsOptions&, float*, float*) {
  not_implemented("fit_rotations");
}

std::vector<geometry::TriMesh> VulkanBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>&, float) {
  not_implemented("marching_cubes");
}

std::vector<geometry::ChamferHausdorff> VulkanBackend::chamfer_hausdorff(
    const geometry::ShapeStackView&, const geometry::ShapeStackView&,
    const std::vector<geometry::ShapePair>&) {
  not_implemented("chamfer_hausdorff");
}

geometry::RowMatrixXd VulkanBackend::chamfer_hausdorff(const geometry::ShapeStackView&,
                                                       const geometry::ShapeStackView&,
                                                       geometry::ChamferMeasure) {
  not_implemented("chamfer_hausdorff (all pairs)");
}

}  // namespace arapd::gpu
