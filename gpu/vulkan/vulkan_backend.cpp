#include "gpu/vulkan/vulkan_backend.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/kernels/marching_cubes_table.h"
#include "gpu/argument_checks.h"
#include "gpu/point_grid.h"
#include "gpu/vulkan/vulkan_buffer.h"
#include "gpu/vulkan/vulkan_context.h"
#include "gpu/vulkan/vulkan_pipeline.h"
#include "shaders/chamfer_grid_spv.h"
#include "shaders/chamfer_hausdorff_spv.h"
#include "shaders/fit_rotations_spv.h"
#include "shaders/marching_cubes_signs_spv.h"
#include "shaders/marching_cubes_spv.h"
#include "shaders/percentile_fallback_spv.h"
#include "shaders/percentile_spv.h"
#include "shaders/scan_spv.h"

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
// Rows per submission are also capped by bytes, so a huge input does not ask for a staging and a
// device buffer of maxStorageBufferRange each (up to 4 GiB on desktop GPUs).
constexpr std::int64_t kMaxChunkBytes = std::int64_t{256} << 20;

// Host mirror of the push-constant block of shaders/chamfer_hausdorff.comp.
struct ChamferPush {
  std::uint32_t groups_per_job;  // workgroups per directed job: ceil(largest set / kChamferGroup)
  std::uint32_t num_jobs;        // directed jobs in this dispatch
  std::uint32_t pad0;
  std::uint32_t pad1;
};
static_assert(sizeof(ChamferPush) == 16,
              "must match the push_constant block of chamfer_hausdorff.comp");

// Host mirror of `struct Job` of shaders/chamfer_hausdorff.comp (std430: 8 uints).
struct ChamferJob {
  std::uint32_t query_offset;  // in points
  std::uint32_t query_count;
  std::uint32_t target_offset;  // in points
  std::uint32_t target_count;
  std::uint32_t out_offset;  // in floats of the result buffer
  std::uint32_t pad[3];
};
static_assert(sizeof(ChamferJob) == 32, "must match struct Job of chamfer_hausdorff.comp");

constexpr std::uint32_t kChamferGroup = 128;     // local_size_x of chamfer_hausdorff.comp
constexpr std::uint32_t kChamferGridGroup = 64;  // local_size_x of chamfer_grid.comp

// Host mirror of a job of shaders/chamfer_grid.comp: three rgba32ui texels.
struct GridJob {
  std::uint32_t query_first;  // texel of the first query in the points view
  std::uint32_t query_count;
  std::uint32_t out_offset;    // in floats of the result buffer
  std::uint32_t point_offset;  // texel of the target grid's first point
  float origin[3];             // the target grid (gpu/point_grid.h)
  float h;
  std::uint32_t dims[3];
  std::uint32_t cell_offset;  // texel of the target grid's first cell in the cells view
};
static_assert(sizeof(GridJob) == 48, "must match the jobs of chamfer_grid.comp");
constexpr std::int64_t kGridJobTexels = sizeof(GridJob) / 16;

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

// Host mirror of the push-constant block of shaders/marching_cubes.comp.
struct MarchingCubesPush {
  std::uint32_t mode;             // 0 signs (marching_cubes_signs.comp), 1 count, 2 generate
  std::uint32_t num_grids;        // entries of the grid table
  std::uint32_t groups_per_grid;  // workgroups serving each grid
  std::uint32_t active_lists;     // work word of the active-item lists (grid g's at item_start)
  float iso;
  std::uint32_t mask_base;      // work word of the first sign mask
  std::uint32_t item_records;   // work record (4 words) of the batch's first item
  std::uint32_t row_records;    // work record of the batch's first row
  std::uint32_t active_counts;  // work word of the active-item counters, then the flags
  std::uint32_t last_texel;     // the last texel of the values view
  std::uint32_t pad[2];
};
static_assert(sizeof(MarchingCubesPush) == 48,
              "must match the push_constant block of marching_cubes.comp");

// Host mirror of a grid-table entry of shaders/marching_cubes.comp (8 words).
struct McGrid {
  std::uint32_t nx, ny, nz;
  std::uint32_t segs;          // 32-sample segments per row, ceil(nz / 32)
  std::uint32_t value_offset;  // values word of sample (0, 0, 0)
  std::uint32_t item_start;    // the grid's first item in the batch
  std::uint32_t row_start;     // the grid's first row in the batch
  std::uint32_t pad;
};
static_assert(sizeof(McGrid) == 32, "must match the grid table of marching_cubes.comp");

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

constexpr std::int64_t kMarchingCubesGroup = 256;  // local_size_x of marching_cubes.comp
constexpr std::int64_t kMcSegment = 32;            // samples per item (one mask word)
constexpr std::int64_t kScanTile = 1024;           // records per workgroup and step of scan.comp
constexpr std::int64_t kScanOneGroupTiles = 8;     // see record_mc_scan
// Workgroups of a scan dispatch at most: each one of the second pass sums up to this many
// per-workgroup sums itself.
constexpr std::int64_t kScanMaxGroups = 4096;
// Case table words: per case, its triangles' edges (4 bits each) and its triangle count.
constexpr std::size_t kMcTableWords = 512;

// Where marching_cubes.comp and scan.comp keep a batch in the work buffer: the case table, the
// grid table, one sign mask per item, then in records of 4 words (uvec4, rgba32ui texels) one
// per item, one per row of every grid and a final zero one (scanned: the batch's totals), then
// the active-item counters and the non-finite flags (one word each per grid; zeroed with the
// final record), the scan's per-workgroup sums (records) and the active-item lists (one word per
// item). Offsets of records count records, of words words.
struct McLayout {
  std::int64_t mask_base = 0;      // word
  std::int64_t item_records = 0;   // record
  std::int64_t row_records = 0;    // record
  std::int64_t num_rows = 0;       // row records, the final zero one included
  std::int64_t active_counts = 0;  // word
  std::int64_t sums_offset = 0;    // record
  std::int64_t active_lists = 0;   // word
  std::int64_t words = 0;          // the whole buffer, a multiple of 4
};

McLayout mc_layout(std::int64_t num_grids, std::int64_t items, std::int64_t rows) {
  McLayout l;
  l.mask_base = static_cast<std::int64_t>(kMcTableWords) + 8 * num_grids;
  l.item_records = (l.mask_base + items + 3) / 4;
  l.row_records = l.item_records + items;
  l.num_rows = rows + 1;
  l.active_counts = 4 * (l.row_records + l.num_rows);
  l.sums_offset = (l.active_counts + 2 * num_grids + 3) / 4;
  l.active_lists = 4 * (l.sums_offset + kScanMaxGroups);
  l.words = (l.active_lists + items + 3) / 4 * 4;
  return l;
}

// Samples of a grid as the Vulkan kernels read them: rows (i, j) of mc_row_stride samples, nz
// rounded up to 4 (padded with zeros where nz % 4 != 0), so that every 32-sample segment starts
// on a 16-byte rgba32f texel; where nz % 4 == 0 that is the caller's own layout.
std::int64_t mc_row_stride(const geometry::ScalarGridView& g) {
  return (g.nz + 3) / 4 * 4;
}
std::int64_t mc_padded_values(const geometry::ScalarGridView& g) {
  return g.nx * g.ny * mc_row_stride(g);
}

// The non-finite sample scan of geometry/kernels/marching_cubes.cpp (check_mc_grid, in
// gpu/argument_checks.h, has its grid checks), with the same error kind and messages.

void check_mc_values(const geometry::ScalarGridView& g) {
  for (geometry::Index i = 0; i < g.nx; ++i) {
    for (geometry::Index j = 0; j < g.ny; ++j) {
      for (geometry::Index k = 0; k < g.nz; ++k) {
        const float x = g.at(i, j, k);
        if (!std::isfinite(x)) {
          std::ostringstream s;
          s << "marching_cubes: grid value [" << i << ", " << j << ", " << k << "] of the " << g.nx
            << "x" << g.ny << "x" << g.nz << " grid is " << x << "; expected a finite float";
          throw geometry::InputError(s.str());
        }
      }
    }
  }
}

// Transfer writes -> shader reads, or shader writes -> transfer reads, on the whole device.
void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags src_stage,
                    vk::AccessFlags src, vk::PipelineStageFlags dst_stage, vk::AccessFlags dst) {
  const vk::MemoryBarrier barrier(src, dst);
  cmd.pipelineBarrier(src_stage, dst_stage, {}, barrier, {}, {});
}

// Shader writes -> shader reads and writes of the next pass (the scan rewrites its input).
void compute_barrier(const vk::raii::CommandBuffer& cmd) {
  memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                 vk::PipelineStageFlagBits::eComputeShader,
                 vk::AccessFlagBits::eShaderRead | vk::AccessFlagBits::eShaderWrite);
}

// A copy of kernel results into host-visible memory: one copyBuffer of `regions`.
struct ResultCopy {
  vk::Buffer src;
  vk::Buffer dst;
  std::vector<vk::BufferCopy> regions;
};

// Makes what the shaders recorded before wrote visible to the host: one barrier where they
// wrote the host-visible memory themselves (no copies: device-local readback memory, as on
// lavapipe), else the copies between a shader -> transfer and a transfer -> host barrier.
void results_to_host(const vk::raii::CommandBuffer& cmd, const std::vector<ResultCopy>& copies) {
  if (copies.empty()) {
    memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                   vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    return;
  }
  memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                 vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferRead);
  for (const ResultCopy& c : copies) cmd.copyBuffer(c.src, c.dst, c.regions);
  memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                 vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
}

}  // namespace

struct VulkanBackend::Impl {
  VulkanBackendOptions options;
  VulkanContext context;
  BufferPool pool{context};
  ComputePipeline percentile{
      context,
      shaders::kPercentileSpv,
      {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint}, {}},
      sizeof(PercentilePush)};
  ComputePipeline percentile_fallback{context, shaders::kPercentileFallbackSpv, 3,
                                      sizeof(PercentilePush)};
  ComputePipeline chamfer{context, shaders::kChamferHausdorffSpv, 3, sizeof(ChamferPush)};
  ComputePipeline chamfer_grid{
      context,
      shaders::kChamferGridSpv,
      {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
       {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32Uint},
       {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint},
       {}},
      sizeof(ChamferPush)};
  ComputePipeline fit{context,
                      shaders::kFitRotationsSpv,
                      {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
                       {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sint},
                       {},
                       {}},
                      sizeof(FitPush)};
  ComputePipeline mc{context,
                     shaders::kMarchingCubesSpv,
                     {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
                      {},
                      {},
                      {},
                      {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32Uint},
                      {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32Uint},
                      {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint},
                      {}},
                     sizeof(MarchingCubesPush)};
  ComputePipeline mc_signs{
      context,
      shaders::kMarchingCubesSignsSpv,
      {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat}, {}},
      sizeof(MarchingCubesPush)};
  ComputePipeline mc_scan{
      context,
      shaders::kScanSpv,
      {{}, {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint}},
      sizeof(ScanPush)};

  explicit Impl(const VulkanBackendOptions& o) : options(o) {
    if (context.limits().maxComputeWorkGroupSize[0] < kPercentileGroup ||
        context.limits().maxComputeWorkGroupInvocations < kPercentileGroup) {
      throw std::runtime_error("vulkan: " + context.info().name + " cannot run workgroups of " +
                               std::to_string(kPercentileGroup) + " invocations");
    }
  }

  // Both directions of every pair (validated by the caller); see chamfer_pairs below.
  std::vector<geometry::ChamferHausdorff> chamfer_pairs(
      const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
      const std::vector<geometry::ShapePair>& pairs);
  // The validated grids[batch[b]] (each with >= 2 samples per axis, within the limits checked by
  // VulkanBackend::marching_cubes) into meshes[batch[b]]; see VulkanBackend::marching_cubes.
  void marching_cubes_batch(const std::vector<geometry::ScalarGridView>& grids,
                            const std::vector<std::size_t>& batch, float iso,
                            std::vector<geometry::TriMesh>& meshes);
  // Records one marching_cubes.comp pass over push.num_grids grids of at most max_items items
  // each, then a barrier.
  void record_mc_pass(const vk::raii::CommandBuffer& cmd, MarchingCubesPush push,
                      std::int64_t max_items) const;
  // Records scan.comp over the counts of `layout` (reduce, scan), barriers after each.
  void record_mc_scan(const vk::raii::CommandBuffer& cmd, const McLayout& layout) const;
  // Workgroups per copy for `wanted` (>= 1) per copy of `copies` (one per grid) of
  // marching_cubes.comp or scan.comp, whose invocations stride over the rest: in all at most
  // maxComputeWorkGroupCount[0], and on a CPU-type device (lavapipe: a few microseconds of
  // thread-pool overhead per workgroup) about four per hardware thread; per copy at most the
  // test option; at least 1.
  std::int64_t mc_groups(std::int64_t wanted, std::int64_t copies) const;
  // Texels a texel view may hold: maxTexelBufferElements, at most 2^31 - 1 (texel indices are
  // int in the shaders), at most `option` where that test option is set (> 0).
  std::int64_t texel_limit(std::int64_t option = 0) const {
    std::int64_t t = std::min<std::int64_t>(context.limits().maxTexelBufferElements, 0x7fffffff);
    return option > 0 ? std::min(t, option) : t;
  }
};

std::int64_t VulkanBackend::Impl::mc_groups(std::int64_t wanted, std::int64_t copies) const {
  std::int64_t total = context.limits().maxComputeWorkGroupCount[0];
  if (context.info().type == "cpu") {
    total = std::min<std::int64_t>(
        total, 4 * std::max<std::int64_t>(1, std::thread::hardware_concurrency()));
  }
  std::int64_t groups = std::min(wanted, total / copies);
  if (options.max_marching_cubes_groups_per_dispatch > 0) {
    groups = std::min(groups, options.max_marching_cubes_groups_per_dispatch);
  }
  return std::max<std::int64_t>(1, groups);
}

void VulkanBackend::Impl::record_mc_pass(const vk::raii::CommandBuffer& cmd, MarchingCubesPush push,
                                         std::int64_t max_items) const {
  const std::int64_t wanted = (max_items + kMarchingCubesGroup - 1) / kMarchingCubesGroup;
  const std::int64_t groups = mc_groups(wanted, push.num_grids);
  push.groups_per_grid = static_cast<std::uint32_t>(groups);
  (push.mode == 0u ? mc_signs : mc)
      .record(cmd, push, static_cast<std::uint32_t>(groups * push.num_grids));
  compute_barrier(cmd);
}

void VulkanBackend::Impl::record_mc_scan(const vk::raii::CommandBuffer& cmd,
                                         const McLayout& layout) const {
  const std::int64_t n = layout.num_rows;
  const std::int64_t tiles = (n + kScanTile - 1) / kScanTile;
  // On a CPU-type device a scan of up to kScanOneGroupTiles tiles is one workgroup's (lavapipe:
  // one thread's) work, cheaper than the second dispatch it saves: with one workgroup there are
  // no per-workgroup sums to reduce.
  const std::int64_t wanted = std::min(
      context.info().type == "cpu" && tiles <= kScanOneGroupTiles ? 1 : tiles, kScanMaxGroups);
  const std::int64_t groups0 = mc_groups(wanted, 1);
  const std::int64_t chunk = (tiles + groups0 - 1) / groups0 * kScanTile;
  const std::int64_t groups = (n + chunk - 1) / chunk;
  for (std::uint32_t mode : {0u, 1u}) {
    if (mode == 0u && groups == 1) continue;
    const ScanPush push{mode,
                        static_cast<std::uint32_t>(n),
                        static_cast<std::uint32_t>(layout.row_records),
                        static_cast<std::uint32_t>(layout.sums_offset),
                        static_cast<std::uint32_t>(chunk),
                        {0u, 0u, 0u}};
    mc_scan.record(cmd, push, static_cast<std::uint32_t>(groups));
    compute_barrier(cmd);
  }
}

void VulkanBackend::Impl::marching_cubes_batch(const std::vector<geometry::ScalarGridView>& grids,
                                               const std::vector<std::size_t>& batch, float iso,
                                               std::vector<geometry::TriMesh>& meshes) {
  const std::size_t G = batch.size();
  std::vector<McGrid> table(G);
  std::int64_t num_values = 0, items = 0, rows = 0, max_items = 0, max_rows = 0;
  for (std::size_t b = 0; b < G; ++b) {
    const geometry::ScalarGridView& g = grids[batch[b]];
    const std::int64_t segs = (g.nz + kMcSegment - 1) / kMcSegment;
    max_items = std::max(max_items, g.nx * g.ny * segs);
    max_rows = std::max<std::int64_t>(max_rows, g.nx * g.ny);  // the count pass's unit
    table[b] = {static_cast<std::uint32_t>(g.nx),       static_cast<std::uint32_t>(g.ny),
                static_cast<std::uint32_t>(g.nz),       static_cast<std::uint32_t>(segs),
                static_cast<std::uint32_t>(num_values), static_cast<std::uint32_t>(items),
                static_cast<std::uint32_t>(rows),       0u};
    num_values += mc_padded_values(g);
    items += g.nx * g.ny * segs;
    rows += g.nx * g.ny;
  }
  const McLayout layout = mc_layout(static_cast<std::int64_t>(G), items, rows);
  const std::int64_t range = context.limits().maxStorageBufferRange;

  // Buffers (at most 7, within BufferPool::kMaxFree): the values (a single grid whose rows need
  // no padding is read in place where the device imports host memory as device-local memory:
  // lavapipe; else staged, then copied to the device unless the staging memory is device-local),
  // upload staging for the case and grid tables, device work (tables, masks, records, scan
  // sums, counters, active lists), the totals' readback; for (2) device vertices and triangles
  // and their readback. No host thread pool: OpenMP's workers spin after a parallel region and
  // took the cores from lavapipe's (the 128^3 call ran ~1.4x slower).
  bool split = false;
  {
    const vk::DeviceSize values_size = static_cast<vk::DeviceSize>(num_values) * 4;
    const vk::DeviceSize meta_size = static_cast<vk::DeviceSize>(layout.mask_base) * 4;
    const vk::DeviceSize work_size = static_cast<vk::DeviceSize>(layout.words) * 4;
    const vk::DeviceSize totals_size = static_cast<vk::DeviceSize>(G + 1) * 16 + 2 * G * 4;
    std::optional<HostImport> imported;
    {
      const geometry::ScalarGridView& g = grids[batch[0]];
      if (options.import_host_memory && G == 1 && mc_row_stride(g) == g.nz &&
          reinterpret_cast<std::uintptr_t>(g.values) % 16 == 0) {
        imported = import_host_memory(context, g.values, values_size);
        if (imported && (imported->buffer.size % 16 != 0 ||
                         static_cast<std::int64_t>(imported->buffer.size / 16) >
                             texel_limit(options.max_marching_cubes_texels))) {
          imported.reset();
        }
      }
    }
    const vk::DeviceSize staged_values = imported ? 0 : values_size;
    BufferPool::Lease upload = pool.acquire(staged_values + meta_size, MemoryKind::kUpload);
    const bool copy_values = !imported && !upload->device_local;
    BufferPool::Lease values_dev;
    if (copy_values) values_dev = pool.acquire(values_size, MemoryKind::kDevice);
    const VulkanBuffer& values_buf = imported      ? imported->buffer
                                     : copy_values ? *values_dev
                                                   : *upload;
    const vk::DeviceSize values_view = imported ? imported->buffer.size : values_size;
    BufferPool::Lease work_dev = pool.acquire(work_size, MemoryKind::kDevice);
    BufferPool::Lease totals_back = pool.acquire(totals_size, MemoryKind::kReadback);

    auto* staged = static_cast<char*>(upload->mapped);
    if (imported) {
      table[0].value_offset = static_cast<std::uint32_t>(imported->offset / 4);
    } else {
      for (std::size_t b = 0; b < G; ++b) {
        const geometry::ScalarGridView& g = grids[batch[b]];
        float* out = reinterpret_cast<float*>(staged) + table[b].value_offset;
        const std::int64_t pz = mc_row_stride(g);
        if (pz == g.nz) {
          std::memcpy(out, g.values, static_cast<std::size_t>(g.num_values()) * 4);
          continue;
        }
        for (std::int64_t r = 0; r < g.nx * g.ny; ++r, out += pz) {
          std::memcpy(out, g.values + r * g.nz, static_cast<std::size_t>(g.nz) * 4);
          std::fill(out + g.nz, out + pz, 0.0f);
        }
      }
    }
    auto* words = reinterpret_cast<std::uint32_t*>(staged + staged_values);
    const geometry::MarchingCubesTable& t = geometry::marching_cubes_table();
    for (int c = 0; c < 256; ++c) {
      // marching_cubes.comp's triangle loop relies on it.
      if ((t.num_triangles[c] > 0) != (c != 0 && c != 255)) {
        throw std::logic_error("marching_cubes: case " + std::to_string(c) +
                               " of the table has no triangle");
      }
      std::uint64_t packed = std::uint64_t{static_cast<std::uint32_t>(t.num_triangles[c])} << 60;
      for (int e = 0; e < 3 * t.num_triangles[c]; ++e) {
        packed |= std::uint64_t{static_cast<std::uint32_t>(t.triangles[c][e])} << (4 * e);
      }
      words[2 * c] = static_cast<std::uint32_t>(packed);
      words[2 * c + 1] = static_cast<std::uint32_t>(packed >> 32);
    }
    std::memcpy(words + kMcTableWords, table.data(), G * sizeof(McGrid));

    // (1) signs, counts, scan; read back the scanned row records at the grid boundaries (record
    // b: the first vertex and first triangle of grid b in the batch, record G: the batch's #V and
    // #F), the active-item counts (words 4 (G + 1) + b) and the non-finite flags (after them).
    std::vector<vk::BufferCopy> boundaries;
    for (std::size_t b = 0; b <= G; ++b) {
      const std::int64_t row = layout.row_records + (b < G ? table[b].row_start : rows);
      boundaries.emplace_back(static_cast<vk::DeviceSize>(row) * 16, b * 16, 16);
    }
    boundaries.emplace_back(static_cast<vk::DeviceSize>(layout.active_counts) * 4, (G + 1) * 16,
                            2 * G * 4);
    // The final record, the counters and the flags.
    const std::int64_t zero_from = 4 * (layout.row_records + rows);
    const vk::DeviceSize zero_bytes =
        static_cast<vk::DeviceSize>(layout.active_counts + 2 * G - zero_from) * 4;
    mc.bind({{&values_buf, values_view},
             {&*work_dev, work_size},
             {&*work_dev, work_size},  // passes 0 and 1 write no vertices or triangles
             {&*work_dev, work_size},
             {&*work_dev, work_size},
             {&*work_dev, work_size},
             {&*work_dev, work_size},
             {&*work_dev, work_size}});
    mc_signs.bind({{&values_buf, values_view}, {&*work_dev, work_size}});
    mc_scan.bind({{&*work_dev, work_size}, {&*work_dev, work_size}});
    MarchingCubesPush push{0u,
                           static_cast<std::uint32_t>(G),
                           0u,
                           static_cast<std::uint32_t>(layout.active_lists),
                           iso,
                           static_cast<std::uint32_t>(layout.mask_base),
                           static_cast<std::uint32_t>(layout.item_records),
                           static_cast<std::uint32_t>(layout.row_records),
                           static_cast<std::uint32_t>(layout.active_counts),
                           static_cast<std::uint32_t>(values_view / 16 - 1),
                           {0u, 0u}};
    context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (copy_values) {
        cmd.copyBuffer(*upload->buffer, *values_dev->buffer, vk::BufferCopy(0, 0, values_size));
      }
      cmd.copyBuffer(*upload->buffer, *work_dev->buffer,
                     vk::BufferCopy(staged_values, 0, meta_size));
      cmd.fillBuffer(*work_dev->buffer, static_cast<vk::DeviceSize>(zero_from) * 4, zero_bytes, 0u);
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eComputeShader,
                     vk::AccessFlagBits::eShaderRead | vk::AccessFlagBits::eShaderWrite);
      push.mode = 0u;
      record_mc_pass(cmd, push, max_items);
      push.mode = 1u;
      record_mc_pass(cmd, push, max_rows);
      record_mc_scan(cmd, layout);
      results_to_host(cmd, {{*work_dev->buffer, *totals_back->buffer, boundaries}});
    });
    // first_v[b], first_t[b]: grid b's first vertex and triangle in the batch (b = G: totals).
    std::vector<std::int64_t> first_v(G + 1), first_t(G + 1);
    const auto* back = static_cast<const std::uint32_t*>(totals_back->mapped);
    for (std::size_t b = 0; b <= G; ++b) {
      first_v[b] = back[4 * b];
      first_t[b] = back[4 * b + 1];
    }
    const std::int64_t total_v = first_v[G], total_t = first_t[G];
    const std::int64_t max_active = *std::max_element(back + 4 * (G + 1), back + 4 * (G + 1) + G);
    for (std::size_t b = 0; b < G; ++b) {
      if (back[4 * (G + 1) + G + b] == 0) continue;
      try {  // the first non-finite sample, with the message of geometry/kernels/marching_cubes.cpp
        check_mc_values(grids[batch[b]]);
      } catch (const geometry::InputError& e) {
        throw geometry::InputError("grid " + std::to_string(batch[b]) + ": " + e.what());
      }
      throw std::logic_error("marching_cubes: the device flagged a non-finite sample in grid " +
                             std::to_string(batch[b]) + " that the host does not find");
    }
    constexpr std::int64_t kMaxIndex = std::numeric_limits<geometry::Index>::max();
    for (std::size_t b = 0; b < G; ++b) {
      const std::int64_t nv = first_v[b + 1] - first_v[b];
      const std::int64_t nt = first_t[b + 1] - first_t[b];
      if (nv > kMaxIndex || nt > kMaxIndex) {
        const geometry::ScalarGridView& g = grids[batch[b]];
        throw geometry::InputError(
            "grid " + std::to_string(batch[b]) + ": marching_cubes: the surface of this " +
            std::to_string(g.nx) + "x" + std::to_string(g.ny) + "x" + std::to_string(g.nz) +
            " grid has " + std::to_string(nv) + " vertices and " + std::to_string(nt) +
            " triangles, more than the 2^31 - 1 an Index holds");
      }
    }
    if (total_v == 0 && total_t == 0) return;
    const vk::DeviceSize v_size = std::max<vk::DeviceSize>(16, 16 * total_v);
    const vk::DeviceSize f_size = std::max<vk::DeviceSize>(16, 16 * total_t);  // uvec4 each
    if (static_cast<std::int64_t>(v_size) > range || static_cast<std::int64_t>(f_size) > range) {
      if (G == 1) {
        throw geometry::InputError("grid " + std::to_string(batch[0]) +
                                   ": marching_cubes: the mesh of this grid exceeds the "
                                   "device's maxStorageBufferRange of " +
                                   std::to_string(range) + " bytes on the Vulkan backend");
      }
      split = true;
    } else {
      // (2) generate into buffers of exactly the mesh's size, read back: the readback buffer
      // itself where it is device-local (lavapipe), else device buffers copied into it.
      const vk::DeviceSize align =
          std::max<vk::DeviceSize>(16, context.limits().minStorageBufferOffsetAlignment);
      const vk::DeviceSize f_at = (v_size + align - 1) / align * align;
      BufferPool::Lease out_back = pool.acquire(f_at + f_size, MemoryKind::kReadback);
      const bool in_place = out_back->device_local;
      BufferPool::Lease v_dev, f_dev;
      if (!in_place) {
        v_dev = pool.acquire(v_size, MemoryKind::kDevice);
        f_dev = pool.acquire(f_size, MemoryKind::kDevice);
      }
      mc.bind({{&values_buf, values_view},
               {&*work_dev, work_size},
               in_place ? ComputePipeline::Binding{&*out_back, v_size, 0}
                        : ComputePipeline::Binding{&*v_dev, v_size},
               in_place ? ComputePipeline::Binding{&*out_back, f_size, f_at}
                        : ComputePipeline::Binding{&*f_dev, f_size},
               {&*work_dev, work_size},
               {&*work_dev, work_size},
               {&*work_dev, work_size},
               {&*work_dev, work_size}});
      std::vector<ResultCopy> copies;
      if (!in_place) {
        copies = {{*v_dev->buffer, *out_back->buffer, {vk::BufferCopy(0, 0, v_size)}},
                  {*f_dev->buffer, *out_back->buffer, {vk::BufferCopy(0, f_at, f_size)}}};
      }
      context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        push.mode = 2u;
        record_mc_pass(cmd, push, max_active);  // only the active items
        results_to_host(cmd, copies);
      });
      const auto* vw = static_cast<const std::uint32_t*>(out_back->mapped);
      const char* fw = static_cast<const char*>(out_back->mapped) + f_at;
      static_assert(geometry::MatrixX3i::IsRowMajor, "triangles are filled row by row");
      for (std::size_t b = 0; b < G; ++b) {
        geometry::TriMesh& mesh = meshes[batch[b]];
        const std::int64_t nv = first_v[b + 1] - first_v[b];
        const std::int64_t nt = first_t[b + 1] - first_t[b];
        mesh.V.resize(nv, 3);
        mesh.F.resize(nt, 3);
        const Eigen::RowVector3d& o = grids[batch[b]].box.origin;
        const Eigen::RowVector3d& h = grids[batch[b]].box.spacing;
        const std::uint32_t* src = vw + 4 * first_v[b];
        for (std::int64_t v = 0; v < nv; ++v, src += 4) {
          float t;
          std::memcpy(&t, &src[3], sizeof t);
          double p[3] = {static_cast<double>(src[0] & 0x3fffffffu), static_cast<double>(src[1]),
                         static_cast<double>(src[2])};
          p[src[0] >> 30] += static_cast<double>(t);
          for (int c = 0; c < 3; ++c) mesh.V(v, c) = o[c] + h[c] * p[c];
        }
        const auto* tri = reinterpret_cast<const std::uint32_t*>(fw) + 4 * first_t[b];
        for (std::int64_t f = 0; f < nt; ++f, tri += 4) {
          for (int c = 0; c < 3; ++c) mesh.F(f, c) = static_cast<geometry::Index>(tri[c]);
        }
      }
    }
  }
  if (split) {  // the buffers above are back in the pool
    const std::vector<std::size_t> lo(batch.begin(), batch.begin() + G / 2);
    const std::vector<std::size_t> hi(batch.begin() + G / 2, batch.end());
    marching_cubes_batch(grids, lo, iso, meshes);
    marching_cubes_batch(grids, hi, iso, meshes);
  }
}

// Directed job 2k is pairs[k].a of A -> pairs[k].b of B, job 2k + 1 the reverse. The jobs go in
// chunks bounded by maxComputeWorkGroupCount[0], maxStorageBufferRange (result buffer) and
// kMaxChunkBytes, one submission each. The shader writes each query's float32 min squared
// distance; the host reduces them in double (mean of sqrt, mean of squares, max), reading back
// one float per query point.
// Brute force: both stacks are uploaded once per call into one device buffer (A then B) and
// stay resident. The grid method (VulkanBackendOptions::chamfer_method) instead uploads, once
// per call, a grid per shape of both stacks (gpu/point_grid.h: A's grids then B's), read through
// texel buffers (chamfer_grid.comp): the points sorted by cell padded to xyzw, the cells as
// (start, end) pairs, and three texels per job naming the query range and the target grid
// whole; these are bound directly where upload memory is device-local (lavapipe), else copied.
// Both methods write the results into the readback buffer where it is device-local.
// maxTexelBufferElements bounds each view (the points and the cells of all grids of a call; an
// InputError names the sizes beyond it).
std::vector<geometry::ChamferHausdorff> VulkanBackend::Impl::chamfer_pairs(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  if (pairs.empty()) return {};
  const vk::PhysicalDeviceLimits& limits = context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t na = A.num_points, nb = B.num_points;
  const std::int64_t a_points = A.num_shapes * na, b_points = B.num_shapes * nb;
  // One collection against itself (the all-pairs matrix of a set): B's points and grids are A's,
  // uploaded and built once.
  const bool same = same_collection(A, B);
  const std::int64_t b_shape0 = same ? 0 : A.num_shapes;  // B's first shape (grid) in the stack
  const std::int64_t b_point0 = same ? 0 : a_points;      // B's first point in the stack
  const std::int64_t stacked_points = same ? a_points : a_points + b_points;
  const bool grid =
      options.chamfer_method == ChamferMethod::kGrid ||
      (options.chamfer_method == ChamferMethod::kAuto && context.info().type == "cpu");
  const std::int64_t point_bytes = 3 * stacked_points * std::int64_t{sizeof(float)};
  if (!grid && point_bytes > range) {
    throw geometry::InputError("chamfer_hausdorff: the two shape stacks take " +
                               std::to_string(point_bytes) +
                               " bytes, more than the device's maxStorageBufferRange of " +
                               std::to_string(range) + " bytes on the Vulkan backend");
  }
  const std::int64_t group = grid ? kChamferGridGroup : kChamferGroup;
  const std::int64_t n_max = std::max(na, nb);
  const std::int64_t groups_per_job = (n_max + group - 1) / group;
  const std::int64_t max_groups = limits.maxComputeWorkGroupCount[0];
  if (groups_per_job > max_groups || n_max * std::int64_t{sizeof(float)} > range) {
    throw geometry::InputError("chamfer_hausdorff: sets of " + std::to_string(n_max) +
                               " points exceed the device's dispatch limits on the Vulkan "
                               "backend");
  }
  const std::int64_t max_texels = texel_limit();
  const std::int64_t total_jobs = 2 * static_cast<std::int64_t>(pairs.size());
  const std::int64_t out_cap = std::min(range, kMaxChunkBytes) / std::int64_t{sizeof(float)};
  std::int64_t chunk = std::min<std::int64_t>(
      {total_jobs, max_groups / groups_per_job, std::max<std::int64_t>(1, out_cap / n_max)});
  if (grid) chunk = std::min(chunk, max_texels / kGridJobTexels);
  if (options.max_chamfer_jobs_per_dispatch > 0) {
    chunk = std::min(chunk, options.max_chamfer_jobs_per_dispatch);
  }

  // The grid method's tables: A's grids (index a), then B's (index b_shape0 + b).
  PointGrids grids;
  vk::DeviceSize cells_at = 0, inputs_size = 0;  // grid inputs: points xyzw, then the cells
  if (grid) {
    grids = build_point_grids(A.data, A.num_shapes, na);
    if (!same) {
      PointGrids b =
          build_point_grids(B.data, B.num_shapes, nb, static_cast<std::uint32_t>(a_points),
                            static_cast<std::uint32_t>(grids.cell_start.size()));
      grids.grids.insert(grids.grids.end(), b.grids.begin(), b.grids.end());
      grids.cell_start.insert(grids.cell_start.end(), b.cell_start.begin(), b.cell_start.end());
      grids.points.insert(grids.points.end(), b.points.begin(), b.points.end());
    }
    const std::int64_t max_grid_texels = texel_limit(options.max_chamfer_texels);
    const std::int64_t point_texels = stacked_points;
    const std::int64_t cell_texels = static_cast<std::int64_t>(grids.cell_start.size());
    if (point_texels > max_grid_texels || cell_texels > max_grid_texels) {
      throw geometry::InputError(
          "chamfer_hausdorff: the grid method reads the two shape stacks as " +
          std::to_string(point_texels) + " point texels and their grids as " +
          std::to_string(cell_texels) + " cell texels; the Vulkan backend needs each within " +
          "the device's maxTexelBufferElements of " + std::to_string(max_grid_texels) +
          " (ChamferMethod::kBruteForce reads storage buffers instead)");
    }
    const vk::DeviceSize align = std::max<vk::DeviceSize>(16, limits.minTexelBufferOffsetAlignment);
    const vk::DeviceSize xyzw_size = static_cast<vk::DeviceSize>(16 * point_texels);
    cells_at = (xyzw_size + align - 1) / align * align;
    inputs_size = cells_at + static_cast<vk::DeviceSize>(8 * cell_texels);
  }

  const vk::DeviceSize points_size = static_cast<vk::DeviceSize>(point_bytes);
  const vk::DeviceSize job_bytes = grid ? sizeof(GridJob) : sizeof(ChamferJob);
  const vk::DeviceSize jobs_size = static_cast<vk::DeviceSize>(chunk) * job_bytes;
  const vk::DeviceSize out_size = static_cast<vk::DeviceSize>(chunk * n_max) * sizeof(float);
  // Leases: the brute force's points upload and device copy; the grid's inputs upload (and a
  // device copy where it is not device-local); jobs upload and device; results on the device
  // (where readback memory is not device-local) and readback: at most 6 (BufferPool::kMaxFree).
  BufferPool::Lease points_upload, points_device, inputs_device, out_device;
  BufferPool::Lease inputs_upload;
  bool direct = false;
  if (grid) {
    inputs_upload = pool.acquire(inputs_size, MemoryKind::kUpload);
    direct = inputs_upload->device_local;
    if (!direct) inputs_device = pool.acquire(inputs_size, MemoryKind::kDevice);
    auto* staged = static_cast<char*>(inputs_upload->mapped);
    auto* xyzw = reinterpret_cast<float*>(staged);
    for (std::size_t i = 0; 3 * i < grids.points.size(); ++i) {
      std::copy_n(grids.points.data() + 3 * i, 3, xyzw + 4 * i);
      xyzw[4 * i + 3] = 0.0f;
    }
    auto* cell_runs = reinterpret_cast<std::uint32_t*>(staged + cells_at);
    for (std::size_t c = 0; c < grids.cell_start.size(); ++c) {
      cell_runs[2 * c] = grids.cell_start[c];
      // Past a grid's last entry (never fetched: the shader's cells are within the grid).
      cell_runs[2 * c + 1] = c + 1 < grids.cell_start.size() ? grids.cell_start[c + 1] : 0u;
    }
  } else {
    points_upload = pool.acquire(points_size, MemoryKind::kUpload);
    points_device = pool.acquire(points_size, MemoryKind::kDevice);
    auto* staged = static_cast<float*>(points_upload->mapped);
    if (a_points > 0) std::memcpy(staged, A.data, 3 * a_points * sizeof(float));
    if (!same && b_points > 0) {
      std::memcpy(staged + 3 * a_points, B.data, 3 * b_points * sizeof(float));
    }
  }
  BufferPool::Lease jobs_upload = pool.acquire(jobs_size, MemoryKind::kUpload);
  BufferPool::Lease jobs_device = pool.acquire(jobs_size, MemoryKind::kDevice);
  BufferPool::Lease readback = pool.acquire(out_size, MemoryKind::kReadback);
  const bool direct_out = readback->device_local;
  if (!direct_out) out_device = pool.acquire(out_size, MemoryKind::kDevice);
  const VulkanBuffer& out_buf = direct_out ? *readback : *out_device;
  if (grid) {
    const VulkanBuffer& inputs = direct ? *inputs_upload : *inputs_device;
    // Queries from the sorted copy too: neighbouring invocations then search neighbouring
    // cells, so their loops run alike (lavapipe executes 8 lanes in lock step) and hit the same
    // cache lines. The per-point minima are only summed, so their order does not matter.
    chamfer_grid.bind({{&inputs, cells_at, 0},
                       {&inputs, inputs_size - cells_at, cells_at},
                       {&*jobs_device, jobs_size},
                       {&out_buf, out_size}});
  } else {
    chamfer.bind(
        {{&*points_device, points_size}, {&*jobs_device, jobs_size}, {&out_buf, out_size}});
  }

  // Per directed job: sum of distances, sum of squared distances, max distance (double).
  std::vector<geometry::DirectedDistanceSums> sums(static_cast<std::size_t>(total_jobs));
  std::vector<std::uint32_t> out_offsets(static_cast<std::size_t>(chunk) + 1);
  bool inputs_copied = !grid || direct;
  bool points_copied = grid;
  for (std::int64_t first = 0; first < total_jobs; first += chunk) {
    const std::int64_t n = std::min(chunk, total_jobs - first);
    std::uint32_t out_offset = 0;
    for (std::int64_t k = 0; k < n; ++k) {
      const std::int64_t g = first + k;
      const geometry::ShapePair& p = pairs[static_cast<std::size_t>(g / 2)];
      // Query and target: shape indices (grids) and their points in the A-then-B order.
      const bool forward = g % 2 == 0;
      const std::int64_t q_shape = forward ? p.a : b_shape0 + p.b;
      const std::int64_t t_shape = forward ? b_shape0 + p.b : p.a;
      const std::int64_t q_first = forward ? p.a * na : b_point0 + p.b * nb;
      const std::int64_t t_first = forward ? b_point0 + p.b * nb : p.a * na;
      const std::uint32_t q_count = static_cast<std::uint32_t>(forward ? na : nb);
      const std::uint32_t t_count = static_cast<std::uint32_t>(forward ? nb : na);
      out_offsets[static_cast<std::size_t>(k)] = out_offset;
      if (grid) {
        const PointGrid& t = grids.grids[static_cast<std::size_t>(t_shape)];
        GridJob& job = static_cast<GridJob*>(jobs_upload->mapped)[k];
        job.query_first = grids.grids[static_cast<std::size_t>(q_shape)].point_offset;
        job.query_count = q_count;
        job.out_offset = out_offset;
        job.point_offset = t.point_offset;
        std::copy_n(t.origin, 3, job.origin);
        job.h = t.h;
        std::copy_n(t.dims, 3, job.dims);
        job.cell_offset = t.cell_offset;
      } else {
        ChamferJob& job = static_cast<ChamferJob*>(jobs_upload->mapped)[k];
        job = {};
        job.query_offset = static_cast<std::uint32_t>(q_first);
        job.query_count = q_count;
        job.target_offset = static_cast<std::uint32_t>(t_first);
        job.target_count = t_count;
        job.out_offset = out_offset;
      }
      out_offset += q_count;
    }
    out_offsets[static_cast<std::size_t>(n)] = out_offset;
    const vk::DeviceSize n_jobs = static_cast<vk::DeviceSize>(n) * job_bytes;
    const vk::DeviceSize n_out = static_cast<vk::DeviceSize>(out_offset) * sizeof(float);
    const ChamferPush push{static_cast<std::uint32_t>(groups_per_job),
                           static_cast<std::uint32_t>(n), 0u, 0u};
    context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (!points_copied) {
        cmd.copyBuffer(*points_upload->buffer, *points_device->buffer,
                       vk::BufferCopy(0, 0, points_size));
      }
      if (!inputs_copied) {
        cmd.copyBuffer(*inputs_upload->buffer, *inputs_device->buffer,
                       vk::BufferCopy(0, 0, inputs_size));
      }
      cmd.copyBuffer(*jobs_upload->buffer, *jobs_device->buffer, vk::BufferCopy(0, 0, n_jobs));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      (grid ? chamfer_grid : chamfer)
          .record(cmd, push, static_cast<std::uint32_t>(n * groups_per_job));
      if (direct_out) {
        results_to_host(cmd, {});
      } else {
        results_to_host(cmd,
                        {{*out_device->buffer, *readback->buffer, {vk::BufferCopy(0, 0, n_out)}}});
      }
    });
    points_copied = inputs_copied = true;
    const auto* result = static_cast<const float*>(readback->mapped);
    for (std::int64_t k = 0; k < n; ++k) {
      geometry::DirectedDistanceSums& s = sums[static_cast<std::size_t>(first + k)];
      const std::uint32_t begin = out_offsets[static_cast<std::size_t>(k)];
      const std::uint32_t end = out_offsets[static_cast<std::size_t>(k) + 1];
      for (std::uint32_t q = begin; q < end; ++q) {
        const double d2 = result[q];
        const double d = std::sqrt(d2);
        s.sum += d;
        s.sum_sq += d2;
        s.max = std::max(s.max, d);
      }
      s.count += end - begin;
    }
  }

  std::vector<geometry::ChamferHausdorff> out(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    out[k] = geometry::chamfer_hausdorff_from_sums(sums[2 * k], sums[2 * k + 1]);
  }
  return out;
}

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
  // Argument checks and the rank: exactly as geometry/kernels/percentile.cpp, so both backends
  // agree on errors and on k.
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

  // percentile.comp reads the rows through a rgba32ui texel view (four words a texel), the
  // fallback through a storage binding of the same bytes: a binding starts at an `align`-byte
  // offset, so a chunk's first row starts up to align - 4 bytes into it (PercentilePush::first),
  // and it covers whole texels, within maxTexelBufferElements and maxStorageBufferRange.
  constexpr std::int64_t kTexelBytes = 16;
  const vk::PhysicalDeviceLimits& limits = impl_->context.limits();
  const std::int64_t align = static_cast<std::int64_t>(std::max<vk::DeviceSize>(
      {kTexelBytes, limits.minTexelBufferOffsetAlignment, limits.minStorageBufferOffsetAlignment}));
  const std::int64_t max_texels = impl_->texel_limit(impl_->options.max_percentile_texels);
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
  if (impl_->options.max_rows_per_dispatch > 0) {
    chunk = std::min(chunk, impl_->options.max_rows_per_dispatch);
  }

  // The input: where the device can import the caller's array as device-local memory
  // (lavapipe), the kernel reads it in place, with no copy at all (the 55 MB staging memcpy
  // was ~10 ms of the call at the benchmark size, on one thread); else chunk by chunk through
  // a staging buffer, bound directly where its memory is device-local, else copied to the
  // device. The results go to the readback buffer directly where that is device-local.
  const std::int64_t chunk_bytes =
      (chunk * row_bytes + kTexelBytes - 1) / kTexelBytes * kTexelBytes;
  BufferPool& pool = impl_->pool;
  std::optional<HostImport> imported;
  if (impl_->options.import_host_memory) {
    imported =
        import_host_memory(impl_->context, values, static_cast<vk::DeviceSize>(rows * row_bytes));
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
    impl_->percentile.bind({in_binding, out_binding});
    const PercentilePush push{static_cast<std::uint32_t>(cols), static_cast<std::uint32_t>(k - 1),
                              static_cast<std::uint32_t>(n),
                              static_cast<std::uint32_t>((at - offset) / 4)};
    impl_->context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (copy_in) {
        cmd.copyBuffer(*upload->buffer, *device_in->buffer,
                       vk::BufferCopy(0, 0, static_cast<vk::DeviceSize>(bytes)));
        memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer,
                       vk::AccessFlagBits::eTransferWrite,
                       vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      }
      impl_->percentile.record(cmd, push, static_cast<std::uint32_t>(n));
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
      impl_->percentile_fallback.bind({in_binding, out_binding, {&*list, list_bytes}});
      const PercentilePush fallback_push{push.cols, push.rank,
                                         static_cast<std::uint32_t>(flagged.size()), push.first};
      impl_->context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        impl_->percentile_fallback.record(cmd, fallback_push,
                                          static_cast<std::uint32_t>(flagged.size()));
        finish(cmd, n_out);
      });
    }
    std::memcpy(out + first, readback->mapped, n_out);
  }
}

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
void VulkanBackend::fit_rotations(const geometry::ShapeStackView& P,
                                  const geometry::ShapeStackView& Q,
                                  const std::vector<geometry::Index>& pairs,
                                  const geometry::Adjacency& adjacency,
                                  const geometry::FitRotationsOptions& options, float* maps,
                                  float* residuals) {
  check_fit_args(P, Q, pairs, adjacency, options);
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;

  const vk::PhysicalDeviceLimits& limits = impl_->context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t total = P.num_shapes * n;
  const std::int64_t max_texels = impl_->texel_limit();
  const std::int64_t max_point_texels = impl_->texel_limit(impl_->options.max_fit_texels);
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
  if (impl_->options.max_fit_items_per_dispatch > 0) {
    chunk = std::min(chunk, impl_->options.max_fit_items_per_dispatch);
  }

  // Buffers: one upload staging buffer (point groups, then the topology at an aligned offset);
  // where its memory is device-local (lavapipe) the kernel reads it directly, else points and
  // topology are copied to device buffers once; maps and residuals (a minimal 16-byte binding,
  // never written, for an output not asked for) are written into their readback buffers directly
  // where those are device-local, else on the device and copied: at most 7, within
  // BufferPool::kMaxFree so repeated calls reuse them all.
  BufferPool& pool = impl_->pool;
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
    impl_->fit.bind({{&points_buf, g.bytes, g.offset},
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
      impl_->context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        if (!inputs_copied) {
          cmd.copyBuffer(*upload->buffer, *points_device->buffer,
                         vk::BufferCopy(0, 0, points_size));
          cmd.copyBuffer(*upload->buffer, *topo_device->buffer,
                         vk::BufferCopy(topo_offset, 0, topo_size));
          memory_barrier(
              cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
              vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
        }
        impl_->fit.record(cmd, push, groups_x);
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

// All grids of a call at once, in batches as large as the buffer limits allow (values within
// kMaxChunkBytes and maxStorageBufferRange, the work buffer within maxStorageBufferRange), each
// batch in two submissions: (1) upload (on lavapipe the shaders read the staging buffer itself);
// sign masks (shaders/marching_cubes_signs.comp); edge and cube counts of every item (row,
// 32-sample segment) in one pass, with a list of the items that have any; the device scan of all
// counts of the batch (shaders/scan.comp); read back the scan at the grid boundaries (every
// grid's #V and #F) and the list lengths; (2) generate, over the listed items only, into buffers
// of exactly that size, read back. The host maps (i, j, k, t) through the box in double.
// Positions equal the cpu backend's within ~1e-6 spacing (t in float32); F is identical. A batch
// whose mesh would exceed maxStorageBufferRange is split in halves and redone; a grid alone that
// does, or whose values or work buffer exceed the limits, is an InputError.
std::vector<geometry::TriMesh> VulkanBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_mc_grid(grids[s], iso);  // samples: flagged by marching_cubes_signs.comp
    } catch (const geometry::InputError& e) {
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  std::vector<geometry::TriMesh> meshes(grids.size());
  for (geometry::TriMesh& m : meshes) {
    m.V.resize(0, 3);
    m.F.resize(0, 3);
  }
  // A batch's padded samples (one storage binding and one rgba32f view) and its work words (one
  // storage binding, an r32ui and an rgba32ui view) must fit the device's limits.
  const vk::PhysicalDeviceLimits& limits = impl_->context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t max_texels = impl_->texel_limit(impl_->options.max_marching_cubes_texels);
  const std::int64_t value_cap = std::min({range, kMaxChunkBytes, 16 * max_texels});  // bytes
  const std::int64_t work_cap = std::min(range, 4 * max_texels);                      // bytes
  const std::int64_t max_groups = limits.maxComputeWorkGroupCount[0];
  std::vector<std::size_t> batch;
  std::int64_t num_values = 0, items = 0, rows = 0;
  for (std::size_t s = 0; s < grids.size(); ++s) {
    const geometry::ScalarGridView& g = grids[s];
    if (g.nx < 2 || g.ny < 2 || g.nz < 2) continue;  // no cubes: an empty mesh
    const std::int64_t n = mc_padded_values(g);
    const std::int64_t m = g.nx * g.ny * ((g.nz + kMcSegment - 1) / kMcSegment);
    const std::int64_t work_bytes = 4 * mc_layout(1, m, g.nx * g.ny).words;
    if (4 * n > value_cap || work_bytes > work_cap) {
      throw geometry::InputError(
          "grid " + std::to_string(s) + ": marching_cubes: the " + std::to_string(g.nx) + "x" +
          std::to_string(g.ny) + "x" + std::to_string(g.nz) + " grid needs " +
          std::to_string(4 * n) + " bytes of values (rows padded to 32 samples) and " +
          std::to_string(work_bytes) + " bytes of masks and counts; the Vulkan backend needs " +
          "them within " + std::to_string(value_cap) + " and " + std::to_string(work_cap) +
          " bytes (the device's maxStorageBufferRange of " + std::to_string(range) +
          " bytes, maxTexelBufferElements of " + std::to_string(max_texels) + ")");
    }
    // One workgroup per grid at least, so a batch has at most maxComputeWorkGroupCount[0] grids.
    if (!batch.empty() &&
        (4 * (num_values + n) > value_cap ||
         4 * mc_layout(static_cast<std::int64_t>(batch.size()) + 1, items + m, rows + g.nx * g.ny)
                     .words >
             work_cap ||
         static_cast<std::int64_t>(batch.size()) >= max_groups)) {
      impl_->marching_cubes_batch(grids, batch, iso, meshes);
      batch.clear();
      num_values = items = rows = 0;
    }
    batch.push_back(s);
    num_values += n;
    items += m;
    rows += g.nx * g.ny;
  }
  if (!batch.empty()) impl_->marching_cubes_batch(grids, batch, iso, meshes);
  return meshes;
}

std::vector<geometry::ChamferHausdorff> VulkanBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  check_chamfer_pairs(A, B, pairs);
  return impl_->chamfer_pairs(A, B, pairs);
}

geometry::RowMatrixXd VulkanBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                       const geometry::ShapeStackView& B,
                                                       geometry::ChamferMeasure measure) {
  check_chamfer_all(A, B);
  const std::vector<geometry::ShapePair> pairs = all_pairs(A, B);
  const std::vector<geometry::ChamferHausdorff> r = impl_->chamfer_pairs(A, B, pairs);
  const bool same = same_collection(A, B);  // then only a < b was computed; the diagonal is 0
  geometry::RowMatrixXd m = geometry::RowMatrixXd::Zero(A.num_shapes, B.num_shapes);
  for (std::size_t k = 0; k < r.size(); ++k) {
    m(pairs[k].a, pairs[k].b) = geometry::chamfer_measure(r[k], measure);
    if (same) m(pairs[k].b, pairs[k].a) = m(pairs[k].a, pairs[k].b);
  }
  return m;
}

}  // namespace arapd::gpu
