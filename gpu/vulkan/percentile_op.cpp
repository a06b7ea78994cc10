#include "gpu/vulkan/percentile_op.h"

#include <algorithm>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "geometry/core/error.h"
#include "gpu/vulkan/op_support.h"
#include "shaders/percentile_fallback_spv.h"
#include "shaders/percentile_spv.h"

namespace arapd::gpu {
namespace {

// Host mirror of the push-constant block of shaders/percentile.comp (and of
// shaders/percentile_fallback.comp, where `rows` counts the flagged rows it is given).
struct PercentilePush {
  std::uint32_t cols;   // values per row
  std::uint32_t rank;   // 0-based rank to select
  std::uint32_t rows;   // rows (workgroups) in this dispatch
  std::uint32_t first;  // words before the first row in the input binding (its start is aligned)
};
static_assert(sizeof(PercentilePush) == 16,
              "must match the push_constant block of percentile.comp");

// The larger local_size_x of percentile.comp (32) and percentile_fallback.comp (64).
constexpr std::uint32_t kPercentileGroup = 64;
// What percentile.comp writes for a row whose sample window missed the rank (kFallback there): a
// NaN payload that no result has, so the host can pick those rows out of the results.
constexpr std::uint32_t kPercentileFallback = 0xffffffffu;

}  // namespace

PercentileOp::PercentileOp(VulkanContext& context, BufferPool& pool,
                           const VulkanBackendOptions& options)
    : context_(context),
      pool_(pool),
      options_(options),
      select_(context, shaders::kPercentileSpv,
              {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint}, {}},
              sizeof(PercentilePush)),
      fallback_(context, shaders::kPercentileFallbackSpv, 3, sizeof(PercentilePush)) {
  if (context.limits().maxComputeWorkGroupSize[0] < kPercentileGroup ||
      context.limits().maxComputeWorkGroupInvocations < kPercentileGroup) {
    throw std::runtime_error("vulkan: " + context.info().name + " cannot run workgroups of " +
                             std::to_string(kPercentileGroup) + " invocations");
  }
}

void PercentileOp::run(const float* values, std::int64_t rows, std::int64_t cols, std::int64_t k,
                       float* out) {
  // percentile.comp reads the rows through a rgba32ui texel view (four words a texel), the
  // fallback through a storage binding of the same bytes: a binding starts at an `align`-byte
  // offset, so a chunk's first row starts up to align - 4 bytes into it (PercentilePush::first),
  // and it covers whole texels, within maxTexelBufferElements and maxStorageBufferRange.
  constexpr std::int64_t kTexelBytes = 16;
  const vk::PhysicalDeviceLimits& limits = context_.limits();
  const std::int64_t align = static_cast<std::int64_t>(std::max<vk::DeviceSize>(
      {kTexelBytes, limits.minTexelBufferOffsetAlignment, limits.minStorageBufferOffsetAlignment}));
  const std::int64_t max_texels = texel_limit(context_, options_.max_percentile_texels);
  const std::int64_t range =
      std::min<std::int64_t>(limits.maxStorageBufferRange, max_texels * kTexelBytes) / kTexelBytes *
      kTexelBytes;
  const std::int64_t row_bytes = cols * static_cast<std::int64_t>(sizeof(float));
  const std::int64_t slack = align - static_cast<std::int64_t>(sizeof(float));
  if (row_bytes + slack > range) {
    throw geometry::InputError(
        "percentile: a row of " + std::to_string(cols) + " values exceeds the " +
        std::to_string(range - slack) + " bytes a binding takes on this device (" +
        "maxStorageBufferRange, maxTexelBufferElements of 16 bytes) on the Vulkan backend");
  }
  std::int64_t chunk =
      std::min<std::int64_t>({rows, limits.maxComputeWorkGroupCount[0], (range - slack) / row_bytes,
                              std::max<std::int64_t>(1, kMaxChunkBytes / row_bytes)});
  if (options_.max_rows_per_dispatch > 0) {
    chunk = std::min(chunk, options_.max_rows_per_dispatch);
  }

  // The input: where the device can import the caller's array as device-local memory
  // (lavapipe), the kernel reads it in place, with no copy at all (the 55 MB staging memcpy
  // was ~10 ms of the call at the benchmark size, on one thread); else chunk by chunk through
  // a staging buffer, bound directly where its memory is device-local, else copied to the
  // device. The results go to the readback buffer directly where that is device-local.
  const std::int64_t chunk_bytes =
      (chunk * row_bytes + kTexelBytes - 1) / kTexelBytes * kTexelBytes;
  BufferPool& pool = pool_;
  std::optional<HostImport> imported;
  if (options_.import_host_memory) {
    imported = import_host_memory(context_, values, static_cast<vk::DeviceSize>(rows * row_bytes));
    if (imported && imported->buffer.size % kTexelBytes != 0) imported.reset();
  }
  BufferPool::Lease upload, device_in;
  if (!imported) {
    upload = pool.acquire(static_cast<vk::DeviceSize>(chunk_bytes), MemoryKind::kUpload);
    if (!upload->device_local) {
      device_in = pool.acquire(static_cast<vk::DeviceSize>(chunk_bytes), MemoryKind::kDevice);
    }
  }
  const bool copy_in = !imported && !upload->device_local;
  const VulkanBuffer& input = imported ? imported->buffer : copy_in ? *device_in : *upload;
  const vk::DeviceSize out_bytes = static_cast<vk::DeviceSize>(chunk) * sizeof(float);
  BufferPool::Lease readback = pool.acquire(out_bytes, MemoryKind::kReadback);
  BufferPool::Lease device_out;
  if (!readback->device_local) device_out = pool.acquire(out_bytes, MemoryKind::kDevice);
  const VulkanBuffer& output = readback->device_local ? *readback : *device_out;
  // Makes the results of the dispatches recorded before visible to the host.
  const auto finish = [&](const vk::raii::CommandBuffer& cmd, vk::DeviceSize n_out) {
    if (readback->device_local) {
      results_to_host(cmd, {});
    } else {
      results_to_host(cmd,
                      {{*device_out->buffer, *readback->buffer, {vk::BufferCopy(0, 0, n_out)}}});
    }
  };

  for (std::int64_t first = 0; first < rows; first += chunk) {
    const std::int64_t n = std::min(chunk, rows - first);
    const vk::DeviceSize n_out = static_cast<vk::DeviceSize>(n) * sizeof(float);
    std::int64_t at = 0;  // the chunk's first byte in `input`
    if (imported) {
      at = static_cast<std::int64_t>(imported->offset) + first * row_bytes;
    } else {
      std::memcpy(upload->mapped, values + first * cols, static_cast<std::size_t>(n * row_bytes));
    }
    const std::int64_t offset = at / align * align;
    const std::int64_t bytes =
        (at - offset + n * row_bytes + kTexelBytes - 1) / kTexelBytes * kTexelBytes;
    const ComputePipeline::Binding in_binding{&input, static_cast<vk::DeviceSize>(bytes),
                                              static_cast<vk::DeviceSize>(offset)};
    const ComputePipeline::Binding out_binding{&output, out_bytes};
    select_.bind({in_binding, out_binding});
    const PercentilePush push{static_cast<std::uint32_t>(cols), static_cast<std::uint32_t>(k - 1),
                              static_cast<std::uint32_t>(n),
                              static_cast<std::uint32_t>((at - offset) / 4)};
    context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (copy_in) {
        cmd.copyBuffer(*upload->buffer, *device_in->buffer,
                       vk::BufferCopy(0, 0, static_cast<vk::DeviceSize>(bytes)));
        memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer,
                       vk::AccessFlagBits::eTransferWrite,
                       vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      }
      select_.record(cmd, push, static_cast<std::uint32_t>(n));
      finish(cmd, n_out);
    });
    // Rows whose sample window missed the rank come back flagged; the exact radix select runs
    // over those rows only, in a second submission (none on typical data). The chunk's input is
    // still in place (the caller's array, or upload, and device_in where it was copied).
    std::vector<std::uint32_t> flagged;
    const auto* words = static_cast<const std::uint32_t*>(readback->mapped);
    for (std::int64_t i = 0; i < n; ++i) {
      if (words[i] == kPercentileFallback) flagged.push_back(static_cast<std::uint32_t>(i));
    }
    if (!flagged.empty()) {
      const vk::DeviceSize list_bytes = flagged.size() * sizeof(std::uint32_t);
      BufferPool::Lease list = pool.acquire(list_bytes, MemoryKind::kUpload);
      std::memcpy(list->mapped, flagged.data(), list_bytes);
      fallback_.bind({in_binding, out_binding, {&*list, list_bytes}});
      const PercentilePush fallback_push{push.cols, push.rank,
                                         static_cast<std::uint32_t>(flagged.size()), push.first};
      context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        fallback_.record(cmd, fallback_push, static_cast<std::uint32_t>(flagged.size()));
        finish(cmd, n_out);
      });
    }
    std::memcpy(out + first, readback->mapped, n_out);
  }
}

}  // namespace arapd::gpu
