#include "gpu/vulkan/marching_cubes_op.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "geometry/core/error.h"
#include "geometry/kernels/marching_cubes_table.h"
#include "gpu/vulkan/op_support.h"
#include "shaders/marching_cubes_signs_spv.h"
#include "shaders/marching_cubes_spv.h"

namespace arapd::gpu {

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

namespace {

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

constexpr std::int64_t kMarchingCubesGroup = 256;  // local_size_x of marching_cubes.comp
constexpr std::int64_t kMcSegment = 32;            // samples per item (one mask word)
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

}  // namespace

MarchingCubesOp::MarchingCubesOp(VulkanContext& context, BufferPool& pool,
                                 const VulkanBackendOptions& options)
    : context_(context),
      pool_(pool),
      options_(options),
      generate_(context, shaders::kMarchingCubesSpv,
                {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
                 {},
                 {},
                 {},
                 {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32Uint},
                 {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32Uint},
                 {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint},
                 {}},
                sizeof(MarchingCubesPush)),
      signs_(context, shaders::kMarchingCubesSignsSpv,
             {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat}, {}},
             sizeof(MarchingCubesPush)),
      scan_(context, options) {}

void MarchingCubesOp::record_pass(const vk::raii::CommandBuffer& cmd, MarchingCubesPush push,
                                  std::int64_t max_items) const {
  const std::int64_t wanted = (max_items + kMarchingCubesGroup - 1) / kMarchingCubesGroup;
  const std::int64_t groups = workgroups_per_copy(context_, wanted, push.num_grids,
                                                  options_.max_marching_cubes_groups_per_dispatch);
  push.groups_per_grid = static_cast<std::uint32_t>(groups);
  (push.mode == 0u ? signs_ : generate_)
      .record(cmd, push, static_cast<std::uint32_t>(groups * push.num_grids));
  compute_barrier(cmd);
}

void MarchingCubesOp::run_batch(const std::vector<geometry::ScalarGridView>& grids,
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
  const std::int64_t range = context_.limits().maxStorageBufferRange;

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
      if (options_.import_host_memory && G == 1 && mc_row_stride(g) == g.nz &&
          reinterpret_cast<std::uintptr_t>(g.values) % 16 == 0) {
        imported = import_host_memory(context_, g.values, values_size);
        if (imported && (imported->buffer.size % 16 != 0 ||
                         static_cast<std::int64_t>(imported->buffer.size / 16) >
                             texel_limit(context_, options_.max_marching_cubes_texels))) {
          imported.reset();
        }
      }
    }
    const vk::DeviceSize staged_values = imported ? 0 : values_size;
    BufferPool::Lease upload = pool_.acquire(staged_values + meta_size, MemoryKind::kUpload);
    const bool copy_values = !imported && !upload->device_local;
    BufferPool::Lease values_dev;
    if (copy_values) values_dev = pool_.acquire(values_size, MemoryKind::kDevice);
    const VulkanBuffer& values_buf = imported      ? imported->buffer
                                     : copy_values ? *values_dev
                                                   : *upload;
    const vk::DeviceSize values_view = imported ? imported->buffer.size : values_size;
    BufferPool::Lease work_dev = pool_.acquire(work_size, MemoryKind::kDevice);
    BufferPool::Lease totals_back = pool_.acquire(totals_size, MemoryKind::kReadback);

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
    generate_.bind({{&values_buf, values_view},
                    {&*work_dev, work_size},
                    {&*work_dev, work_size},  // passes 0 and 1 write no vertices or triangles
                    {&*work_dev, work_size},
                    {&*work_dev, work_size},
                    {&*work_dev, work_size},
                    {&*work_dev, work_size},
                    {&*work_dev, work_size}});
    signs_.bind({{&values_buf, values_view}, {&*work_dev, work_size}});
    scan_.bind(*work_dev, work_size);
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
    context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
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
      record_pass(cmd, push, max_items);
      push.mode = 1u;
      record_pass(cmd, push, max_rows);
      scan_.record(cmd, layout.num_rows, layout.row_records, layout.sums_offset);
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
          std::max<vk::DeviceSize>(16, context_.limits().minStorageBufferOffsetAlignment);
      const vk::DeviceSize f_at = (v_size + align - 1) / align * align;
      BufferPool::Lease out_back = pool_.acquire(f_at + f_size, MemoryKind::kReadback);
      const bool in_place = out_back->device_local;
      BufferPool::Lease v_dev, f_dev;
      if (!in_place) {
        v_dev = pool_.acquire(v_size, MemoryKind::kDevice);
        f_dev = pool_.acquire(f_size, MemoryKind::kDevice);
      }
      generate_.bind({{&values_buf, values_view},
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
      context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
        push.mode = 2u;
        record_pass(cmd, push, max_active);  // only the active items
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
    run_batch(grids, lo, iso, meshes);
    run_batch(grids, hi, iso, meshes);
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
std::vector<geometry::TriMesh> MarchingCubesOp::run(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  std::vector<geometry::TriMesh> meshes(grids.size());
  for (geometry::TriMesh& m : meshes) {
    m.V.resize(0, 3);
    m.F.resize(0, 3);
  }
  // A batch's padded samples (one storage binding and one rgba32f view) and its work words (one
  // storage binding, an r32ui and an rgba32ui view) must fit the device's limits.
  const vk::PhysicalDeviceLimits& limits = context_.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t max_texels = texel_limit(context_, options_.max_marching_cubes_texels);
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
      run_batch(grids, batch, iso, meshes);
      batch.clear();
      num_values = items = rows = 0;
    }
    batch.push_back(s);
    num_values += n;
    items += m;
    rows += g.nx * g.ny;
  }
  if (!batch.empty()) run_batch(grids, batch, iso, meshes);
  return meshes;
}

}  // namespace arapd::gpu
