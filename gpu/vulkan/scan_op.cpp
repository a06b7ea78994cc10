#include "gpu/vulkan/scan_op.h"

#include <algorithm>

#include "gpu/vulkan/op_support.h"
#include "shaders/scan_spv.h"

namespace arapd::gpu {
namespace {

// Host mirror of the push-constant block of shaders/scan.comp.
struct ScanPush {
  std::uint32_t mode;         // 0 reduce, 1 scan
  std::uint32_t n;            // records to scan
  std::uint32_t offset;       // work record of the first one
  std::uint32_t sums_offset;  // work record of the per-workgroup sums
  std::uint32_t chunk;        // records per workgroup, a multiple of kScanTile
  std::uint32_t pad[3];
};
static_assert(sizeof(ScanPush) == 32, "must match the push_constant block of scan.comp");

constexpr std::int64_t kScanTile = 1024;        // records per workgroup and step of scan.comp
constexpr std::int64_t kScanOneGroupTiles = 8;  // see ScanOp::record

}  // namespace

ScanOp::ScanOp(const VulkanContext& context, const VulkanBackendOptions& options)
    : context_(context),
      options_(options),
      pipeline_(context, shaders::kScanSpv,
                {{}, {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint}},
                sizeof(ScanPush)) {}

void ScanOp::bind(const VulkanBuffer& work, vk::DeviceSize bytes) {
  pipeline_.bind({{&work, bytes}, {&work, bytes}});
}

void ScanOp::record(const vk::raii::CommandBuffer& cmd, std::int64_t n, std::int64_t offset,
                    std::int64_t sums_offset) const {
  const std::int64_t tiles = (n + kScanTile - 1) / kScanTile;
  // On a CPU-type device a scan of up to kScanOneGroupTiles tiles is one workgroup's (lavapipe:
  // one thread's) work, cheaper than the second dispatch it saves: with one workgroup there are
  // no per-workgroup sums to reduce.
  const std::int64_t wanted = std::min(
      context_.info().type == "cpu" && tiles <= kScanOneGroupTiles ? 1 : tiles, kScanMaxGroups);
  const std::int64_t groups0 =
      workgroups_per_copy(context_, wanted, 1, options_.max_marching_cubes_groups_per_dispatch);
  const std::int64_t chunk = (tiles + groups0 - 1) / groups0 * kScanTile;
  const std::int64_t groups = (n + chunk - 1) / chunk;
  for (std::uint32_t mode : {0u, 1u}) {
    if (mode == 0u && groups == 1) continue;
    const ScanPush push{mode,
                        static_cast<std::uint32_t>(n),
                        static_cast<std::uint32_t>(offset),
                        static_cast<std::uint32_t>(sums_offset),
                        static_cast<std::uint32_t>(chunk),
                        {0u, 0u, 0u}};
    pipeline_.record(cmd, push, static_cast<std::uint32_t>(groups));
    compute_barrier(cmd);
  }
}

}  // namespace arapd::gpu
