#include "gpu/vulkan/chamfer_op.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "geometry/core/error.h"
#include "gpu/argument_checks.h"
#include "gpu/point_grid.h"
#include "gpu/vulkan/op_support.h"
#include "shaders/chamfer_grid_spv.h"
#include "shaders/chamfer_hausdorff_spv.h"

namespace arapd::gpu {
namespace {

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

}  // namespace

ChamferOp::ChamferOp(VulkanContext& context, BufferPool& pool, const VulkanBackendOptions& options)
    : context_(context),
      pool_(pool),
      options_(options),
      brute_force_(context, shaders::kChamferHausdorffSpv, 3, sizeof(ChamferPush)),
      grid_(context, shaders::kChamferGridSpv,
            {{vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Sfloat},
             {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32Uint},
             {vk::DescriptorType::eUniformTexelBuffer, vk::Format::eR32G32B32A32Uint},
             {}},
            sizeof(ChamferPush)) {}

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
std::vector<geometry::ChamferHausdorff> ChamferOp::distances(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  if (pairs.empty()) return {};
  const vk::PhysicalDeviceLimits& limits = context_.limits();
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
      options_.chamfer_method == ChamferMethod::kGrid ||
      (options_.chamfer_method == ChamferMethod::kAuto && context_.info().type == "cpu");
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
  const std::int64_t max_texels = texel_limit(context_);
  const std::int64_t total_jobs = 2 * static_cast<std::int64_t>(pairs.size());
  const std::int64_t out_cap = std::min(range, kMaxChunkBytes) / std::int64_t{sizeof(float)};
  std::int64_t chunk = std::min<std::int64_t>(
      {total_jobs, max_groups / groups_per_job, std::max<std::int64_t>(1, out_cap / n_max)});
  if (grid) chunk = std::min(chunk, max_texels / kGridJobTexels);
  if (options_.max_chamfer_jobs_per_dispatch > 0) {
    chunk = std::min(chunk, options_.max_chamfer_jobs_per_dispatch);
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
    const std::int64_t max_grid_texels = texel_limit(context_, options_.max_chamfer_texels);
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
    inputs_upload = pool_.acquire(inputs_size, MemoryKind::kUpload);
    direct = inputs_upload->device_local;
    if (!direct) inputs_device = pool_.acquire(inputs_size, MemoryKind::kDevice);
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
    points_upload = pool_.acquire(points_size, MemoryKind::kUpload);
    points_device = pool_.acquire(points_size, MemoryKind::kDevice);
    auto* staged = static_cast<float*>(points_upload->mapped);
    if (a_points > 0) std::memcpy(staged, A.data, 3 * a_points * sizeof(float));
    if (!same && b_points > 0) {
      std::memcpy(staged + 3 * a_points, B.data, 3 * b_points * sizeof(float));
    }
  }
  BufferPool::Lease jobs_upload = pool_.acquire(jobs_size, MemoryKind::kUpload);
  BufferPool::Lease jobs_device = pool_.acquire(jobs_size, MemoryKind::kDevice);
  BufferPool::Lease readback = pool_.acquire(out_size, MemoryKind::kReadback);
  const bool direct_out = readback->device_local;
  if (!direct_out) out_device = pool_.acquire(out_size, MemoryKind::kDevice);
  const VulkanBuffer& out_buf = direct_out ? *readback : *out_device;
  if (grid) {
    const VulkanBuffer& inputs = direct ? *inputs_upload : *inputs_device;
    // Queries from the sorted copy too: neighbouring invocations then search neighbouring
    // cells, so their loops run alike (lavapipe executes 8 lanes in lock step) and hit the same
    // cache lines. The per-point minima are only summed, so their order does not matter.
    grid_.bind({{&inputs, cells_at, 0},
                {&inputs, inputs_size - cells_at, cells_at},
                {&*jobs_device, jobs_size},
                {&out_buf, out_size}});
  } else {
    brute_force_.bind(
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
    context_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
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
      (grid ? grid_ : brute_force_)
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

geometry::RowMatrixXd ChamferOp::matrix(const geometry::ShapeStackView& A,
                                        const geometry::ShapeStackView& B,
                                        geometry::ChamferMeasure measure) {
  const std::vector<geometry::ShapePair> pairs = all_pairs(A, B);
  const std::vector<geometry::ChamferHausdorff> r = distances(A, B, pairs);
  const bool same = same_collection(A, B);  // then only a < b was computed; the diagonal is 0
  geometry::RowMatrixXd m = geometry::RowMatrixXd::Zero(A.num_shapes, B.num_shapes);
  for (std::size_t k = 0; k < r.size(); ++k) {
    m(pairs[k].a, pairs[k].b) = geometry::chamfer_measure(r[k], measure);
    if (same) m(pairs[k].b, pairs[k].a) = m(pairs[k].a, pairs[k].b);
  }
  return m;
}

}  // namespace arapd::gpu
