#include "gpu/vulkan/fit_rotations_op.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>

#include "geometry/core/error.h"
#include "gpu/vulkan/op_support.h"
#include "shaders/fit_rotations_spv.h"

namespace arapd::gpu {
namespace {

// Host mirror of the push-constant block of shaders/fit_rotations.comp.
struct FitPush {
  std::uint32_t n;           // points per shape
  std::uint32_t num_p;       // P shapes in the points view (its Q slots follow them)
  std::uint32_t first;       // first (pair, vertex) item of this dispatch
  std::uint32_t count;       // items in this dispatch
  std::uint32_t mode;        // 0 rigid, 1 similarity, 2 affine
  std::uint32_t outputs;     // bit 0 maps, bit 1 residuals
  float rcond;               // affine_rcond
  std::uint32_t pairs_base;  // Q slots of the pairs from topology row pairs_base
  std::uint32_t p_first;     // pair of the first P shape in the points view
  std::uint32_t pad[3];
};
static_assert(sizeof(FitPush) == 48, "must match the push_constant block of fit_rotations.comp");

constexpr std::uint32_t kFitGroup = 64;  // local_size_x of fit_rotations.comp

// Binding 1 of fit_rotations.comp in rows of four int32 words: vertex i owns rows 2i, 2i + 1 =
// (valence, ext_row, nb0, nb1), (nb2 .. nb5) (the valence folded into the first row, so one
// fetch gives the valence and two neighbours); neighbours 6.. fill rows of four from ext_row;
// unused slots hold the vertex itself (so dp = dq = 0 there); then the pairs' Q slots from row
// pairs_row.
struct FitTopology {
  std::int64_t ext_rows = 0;   // rows of the ring tails beyond 6 neighbours
  std::int64_t pairs_row = 0;  // first row of the pairs
  std::int64_t rows = 0;       // total rows
};

constexpr geometry::Index kFitRingSlots = 6;  // neighbours in a vertex's own two rows

FitTopology fit_topology(const geometry::Adjacency& adjacency, std::int64_t num_pairs) {
  FitTopology t;
  const geometry::Index n = adjacency.num_vertices();
  for (geometry::Index i = 0; i < n; ++i) {
    t.ext_rows += (std::max(adjacency.degree(i) - kFitRingSlots, 0) + 3) / 4;
  }
  t.pairs_row = 2 * std::int64_t{n} + t.ext_rows;
  t.rows = t.pairs_row + (num_pairs + 3) / 4;
  return t;
}

// slots[b]: pair b's Q shape as a slot of its points view (FitPointGroup).
void write_fit_topology(const geometry::Adjacency& adjacency,
                        const std::vector<std::int32_t>& slots, const FitTopology& t,
                        std::int32_t* out) {
  static_assert(sizeof(geometry::Index) == 4, "topology words are int32");
  const geometry::Index n = adjacency.num_vertices();
  std::int64_t ext = 2 * std::int64_t{n};
  for (geometry::Index i = 0; i < n; ++i) {
    const geometry::Index valence = adjacency.degree(i);
    const geometry::Index* nb = adjacency.begin(i);
    std::int32_t* own = out + 8 * std::int64_t{i};
    own[0] = valence;
    own[1] = static_cast<std::int32_t>(ext);
    for (geometry::Index k = 0; k < kFitRingSlots; ++k) own[2 + k] = k < valence ? nb[k] : i;
    if (valence > kFitRingSlots) {
      std::int32_t* tail = out + 4 * ext;
      const std::int64_t rows = (valence - kFitRingSlots + 3) / 4;
      std::copy(nb + kFitRingSlots, nb + valence, tail);
      std::fill(tail + (valence - kFitRingSlots), tail + 4 * rows, i);
      ext += rows;
    }
  }
  std::int32_t* pairs = out + 4 * t.pairs_row;
  std::copy(slots.begin(), slots.end(), pairs);
  std::fill(pairs + slots.size(), out + 4 * t.rows, 0);
}

// Pairs [first_pair, end_pair) read one points view: their P shapes, then the distinct Q shapes
// they name (q_shapes, slot order), n texels each, from byte `offset` of the points buffer.
struct FitPointGroup {
  std::int64_t first_pair = 0;
  std::int64_t end_pair = 0;
  std::vector<geometry::Index> q_shapes;
  vk::DeviceSize offset = 0;  // bytes, a multiple of the texel offset alignment
  vk::DeviceSize bytes = 0;
};

// Splits the pairs into groups of at most max_texels texels each (greedily, in pair order), with
// slots[b] the slot of pair b's Q shape in its group. max_texels >= 2 n (checked by the caller).
std::vector<FitPointGroup> fit_point_groups(const std::vector<geometry::Index>& pairs,
                                            std::int64_t num_q, std::int64_t n,
                                            std::int64_t max_texels, vk::DeviceSize align,
                                            std::vector<std::int32_t>& slots) {
  std::vector<FitPointGroup> groups;
  std::vector<std::int32_t> slot_of(num_q, -1);  // Q shape -> slot in the current group
  slots.assign(pairs.size(), 0);
  vk::DeviceSize offset = 0;
  auto close = [&](FitPointGroup& g) {
    for (geometry::Index q : g.q_shapes) slot_of[q] = -1;
    g.offset = offset;
    const std::int64_t shapes =
        (g.end_pair - g.first_pair) + static_cast<std::int64_t>(g.q_shapes.size());
    g.bytes = static_cast<vk::DeviceSize>(shapes * n * 16);
    offset += (g.bytes + align - 1) / align * align;
  };
  for (std::int64_t b = 0; b < static_cast<std::int64_t>(pairs.size()); ++b) {
    if (groups.empty()) groups.push_back({b, b, {}, 0, 0});
    FitPointGroup* g = &groups.back();
    const bool new_q = slot_of[pairs[b]] < 0;
    const std::int64_t shapes =
        (b + 1 - g->first_pair) + static_cast<std::int64_t>(g->q_shapes.size()) + (new_q ? 1 : 0);
    if (shapes * n > max_texels) {
      close(*g);
      groups.push_back({b, b, {}, 0, 0});
      g = &groups.back();
    }
    if (slot_of[pairs[b]] < 0) {
      slot_of[pairs[b]] = static_cast<std::int32_t>(g->q_shapes.size());
      g->q_shapes.push_back(pairs[b]);
    }
    slots[b] = slot_of[pairs[b]];
    g->end_pair = b + 1;
  }
  close(groups.back());
  return groups;
}

// Binding 2 of fit_rotations.comp (3 rows of 4 floats per item) into maps (9 floats per item).
void unpad_maps(const float* padded, std::int64_t items, float* out) {
  for (std::int64_t k = 0; k < items; ++k) {
    for (int r = 0; r < 3; ++r) std::memcpy(out + 9 * k + 3 * r, padded + 12 * k + 4 * r, 12);
  }
}

// Binding 0 of fit_rotations.comp for one group: its P shapes then its Q shapes as xyzw (w = 0).
void pad_points_xyzw(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                     const FitPointGroup& g, float* out) {
  const std::int64_t n = P.num_points;
  auto copy_shape = [&](const float* in) {
    for (std::int64_t k = 0; k < n; ++k) {
      out[4 * k] = in[3 * k];
      out[4 * k + 1] = in[3 * k + 1];
      out[4 * k + 2] = in[3 * k + 2];
      out[4 * k + 3] = 0.0f;
    }
    out += 4 * n;
  };
  for (std::int64_t b = g.first_pair; b < g.end_pair; ++b) copy_shape(P.data + 3 * b * n);
  for (geometry::Index q : g.q_shapes) copy_shape(Q.data + 3 * std::int64_t{q} * n);
}

}  // namespace

FitRotationsOp::FitRotationsOp(VulkanContext& context, BufferPool& pool,
                               const VulkanBackendOptions& options)
    : context_(context),
      pool_(pool),
      options_(options),
      pipeline_(context, shaders::kFitRotationsSpv,
                {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
                 {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sint},
                 {},
                 {}},
                sizeof(FitPush)) {}

// One invocation per (pair, vertex) item, item g = pair g / n, vertex g % n. The points (P, and
// the Q shapes the pairs name, padded to xyzw so the shader fetches a point in one texel) and
// the rings (FitTopology) are uploaded once per call and stay resident, read through texel
// buffers (a texel fetch is ~2.5x cheaper than a storage-buffer load on lavapipe; see
// fit_rotations.comp). maxTexelBufferElements bounds a view: the points are chunked into groups
// of pairs whose P and Q shapes fit one view each (FitPointGroup); the topology is one view and
// must fit (no fallback: it is 2 rows per vertex plus ring tails and pairs, so the spec minimum
// of 65536 texels takes meshes of ~30k vertices and desktop drivers' 2^27 any we meet). The
// items of a group go in chunks bounded by maxComputeWorkGroupCount[0] * kFitGroup,
// maxStorageBufferRange and kMaxChunkBytes (of the maps output), one submission each.
void FitRotationsOp::run(const geometry::ShapeStackView& P, const geometry::ShapeStackView& Q,
                         const std::vector<geometry::Index>& pairs,
                         const geometry::Adjacency& adjacency,
                         const geometry::FitRotationsOptions& options, float* maps,
                         float* residuals) {
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;

  const vk::PhysicalDeviceLimits& limits = context_.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t total = P.num_shapes * n;
  const std::int64_t max_texels = texel_limit(context_);
  const std::int64_t max_point_texels = texel_limit(context_, options_.max_fit_texels);
  const FitTopology topology = fit_topology(adjacency, P.num_shapes);
  if (2 * n > max_point_texels || topology.rows > max_texels || total > std::int64_t{0xffffffff}) {
    throw geometry::InputError(
        "fit_rotations: a pair takes " + std::to_string(2 * n) + " texels, the adjacency and " +
        "pairs " + std::to_string(topology.rows) + " texels, over " + std::to_string(total) +
        " (pair, vertex) items; the Vulkan backend needs each within the device's " +
        "maxTexelBufferElements of " + std::to_string(max_point_texels) +
        " and fewer than 2^32 items");
  }
  const vk::DeviceSize align = std::max<vk::DeviceSize>(
      {16, limits.minTexelBufferOffsetAlignment, limits.minStorageBufferOffsetAlignment});
  std::vector<std::int32_t> slots;
  const std::vector<FitPointGroup> groups =
      fit_point_groups(pairs, Q.num_shapes, n, max_point_texels, align, slots);
  const std::int64_t item_bytes = 12 * std::int64_t{sizeof(float)};  // 3 rows padded to vec4
  std::int64_t chunk =
      std::min<std::int64_t>({total, std::int64_t{limits.maxComputeWorkGroupCount[0]} * kFitGroup,
                              range / item_bytes, kMaxChunkBytes / item_bytes});
  if (options_.max_fit_items_per_dispatch > 0) {
    chunk = std::min(chunk, options_.max_fit_items_per_dispatch);
  }

  // Buffers: one upload staging buffer (point groups, then the topology at an aligned offset);
  // where its memory is device-local (lavapipe) the kernel reads it directly, else points and
  // topology are copied to device buffers once; maps and residuals (a minimal 16-byte binding,
  // never written, for an output not asked for) are written into their readback buffers directly
  // where those are device-local, else on the device and copied: at most 7, within
  // BufferPool::kMaxFree so repeated calls reuse them all.
  BufferPool& pool = pool_;
  const vk::DeviceSize points_size = groups.back().offset + groups.back().bytes;
  const vk::DeviceSize topo_offset = (points_size + align - 1) / align * align;
  const vk::DeviceSize topo_size = static_cast<vk::DeviceSize>(16 * topology.rows);
  const vk::DeviceSize maps_size =
      maps ? static_cast<vk::DeviceSize>(chunk * item_bytes) : vk::DeviceSize{16};
  const vk::DeviceSize res_size =
      residuals ? static_cast<vk::DeviceSize>(chunk) * sizeof(float) : vk::DeviceSize{16};
  BufferPool::Lease upload = pool.acquire(topo_offset + topo_size, MemoryKind::kUpload);
  const bool direct = upload->device_local;
  BufferPool::Lease points_device, topo_device;
  if (!direct) {
    points_device = pool.acquire(points_size, MemoryKind::kDevice);
    topo_device = pool.acquire(topo_size, MemoryKind::kDevice);
  }
  const VulkanBuffer& points_buf = direct ? *upload : *points_device;
  const VulkanBuffer& topo_buf = direct ? *upload : *topo_device;
  const vk::DeviceSize topo_at = direct ? topo_offset : 0;
  BufferPool::Lease maps_back = pool.acquire(maps_size, MemoryKind::kReadback);
  BufferPool::Lease res_back = pool.acquire(res_size, MemoryKind::kReadback);
  const bool direct_out = maps_back->device_local && res_back->device_local;
  BufferPool::Lease maps_device, res_device;
  if (!direct_out) {
    maps_device = pool.acquire(maps_size, MemoryKind::kDevice);
    res_device = pool.acquire(res_size, MemoryKind::kDevice);
  }
  const VulkanBuffer& maps_out = direct_out ? *maps_back : *maps_device;
  const VulkanBuffer& res_out = direct_out ? *res_back : *res_device;

  auto* staged = static_cast<char*>(upload->mapped);
  for (const FitPointGroup& g : groups) {
    pad_points_xyzw(P, Q, g, reinterpret_cast<float*>(staged + g.offset));
  }
  write_fit_topology(adjacency, slots, topology,
                     reinterpret_cast<std::int32_t*>(staged + topo_offset));

  std::uint32_t mode = 0;
  if (options.mode == geometry::FitMode::kSimilarity) mode = 1;
  if (options.mode == geometry::FitMode::kAffine) mode = 2;
  const std::uint32_t outputs = (maps ? 1u : 0u) | (residuals ? 2u : 0u);
  bool inputs_copied = direct;
  for (const FitPointGroup& g : groups) {
    pipeline_.bind({{&points_buf, g.bytes, g.offset},
                    {&topo_buf, topo_size, topo_at},
                    {&maps_out, maps_size},
                    {&res_out, res_size}});
    const std::int64_t group_end = g.end_pair * n;
    for (std::int64_t first = g.first_pair * n; first < group_end; first += chunk) {
      const std::int64_t count = std::min(chunk, group_end - first);
      const FitPush push{static_cast<std::uint32_t>(n),
                         static_cast<std::uint32_t>(g.end_pair - g.first_pair),
                         static_cast<std::uint32_t>(first),
                         static_cast<std::uint32_t>(count),
                         mode,
                         outputs,
                         static_cast<float>(options.affine_rcond),
                         static_cast<std::uint32_t>(topology.pairs_row),
                         static_cast<std::uint32_t>(g.first_pair),
                         {0u, 0u, 0u}};
      const vk::DeviceSize n_maps = static_cast<vk::DeviceSize>(count * item_bytes);
      const vk::DeviceSize n_res = static_cast<vk::DeviceSize>(count) * sizeof(float);
      const std::uint32_t groups_x =
          static_cast<std::uint32_t>((count + kFitGroup - 1) / kFitGroup);
      context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        if (!inputs_copied) {
          cmd.copyBuffer(*upload->buffer, *points_device->buffer,
                         vk::BufferCopy(0, 0, points_size));
          cmd.copyBuffer(*upload->buffer, *topo_device->buffer,
                         vk::BufferCopy(topo_offset, 0, topo_size));
          memory_barrier(
              cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
              vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
        }
        pipeline_.record(cmd, push, groups_x);
        std::vector<ResultCopy> copies;
        if (!direct_out && maps) {
          copies.push_back(
              {*maps_device->buffer, *maps_back->buffer, {vk::BufferCopy(0, 0, n_maps)}});
        }
        if (!direct_out && residuals) {
          copies.push_back({*res_device->buffer, *res_back->buffer, {vk::BufferCopy(0, 0, n_res)}});
        }
        results_to_host(cmd, copies);
      });
      inputs_copied = true;
      if (maps) unpad_maps(static_cast<const float*>(maps_back->mapped), count, maps + 9 * first);
      if (residuals) std::memcpy(residuals + first, res_back->mapped, n_res);
    }
  }
}

}  // namespace arapd::gpu
