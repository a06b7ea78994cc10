#include "gpu/vulkan_backend.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "geometry/error.h"
#include "geometry/marching_cubes_table.h"
#include "gpu/vulkan_buffer.h"
#include "gpu/vulkan_context.h"
#include "gpu/vulkan_pipeline.h"
#include "shaders/chamfer_hausdorff_spv.h"
#include "shaders/fit_rotations_spv.h"
#include "shaders/marching_cubes_spv.h"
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

constexpr std::uint32_t kChamferGroup = 128;  // local_size_x of chamfer_hausdorff.comp

// Host mirror of the push-constant block of shaders/fit_rotations.comp.
struct FitPush {
  std::uint32_t n;           // points per shape
  std::uint32_t num_p;       // P shapes (the Q set follows them in the points buffer)
  std::uint32_t first;       // first (pair, vertex) item of this dispatch
  std::uint32_t count;       // items in this dispatch
  std::uint32_t mode;        // 0 rigid, 1 similarity, 2 affine
  std::uint32_t outputs;     // bit 0 maps, bit 1 residuals
  float rcond;               // affine_rcond
  std::uint32_t nbr_base;    // neighbours at topology word nbr_base (= n + 1)
  std::uint32_t pairs_base;  // pairs at topology word pairs_base
  std::uint32_t pad[3];
};
static_assert(sizeof(FitPush) == 48, "must match the push_constant block of fit_rotations.comp");

constexpr std::uint32_t kFitGroup = 64;  // local_size_x of fit_rotations.comp

// The argument checks of geometry::fit_rotations, with the same error kind (InputError) and
// messages. (options.simd concerns the CPU path only and is ignored here.)
void check_fit_sizes(const char* what, std::int64_t n, const geometry::Adjacency& adjacency) {
  if (n != adjacency.num_vertices()) {
    throw geometry::InputError(std::string("fit_rotations: ") + what + " has " + std::to_string(n) +
                               " points per shape, the adjacency has " +
                               std::to_string(adjacency.num_vertices()) + " vertices");
  }
}

// The checks of geometry/chamfer_hausdorff.cpp, with the same error kind (InputError).
void check_stack(const geometry::ShapeStackView& s, const std::string& what) {
  if (s.num_shapes < 0 || s.num_points < 0) {
    throw geometry::InputError(what + ": negative shape stack dimensions");
  }
}

void check_shape(const geometry::ShapeStackView& s, std::int64_t k, const std::string& what) {
  if (s.num_points == 0) {
    throw geometry::InputError(what + ": empty point set (expected at least one point)");
  }
  if (s.data == nullptr) throw geometry::InputError(what + ": null data pointer");
  const float* p = s.shape(k);
  for (std::int64_t i = 0; i < 3 * s.num_points; ++i) {
    if (!std::isfinite(p[i])) {
      throw geometry::InputError(what + ": non-finite coordinate at point " +
                                 std::to_string(i / 3));
    }
  }
}

// Host mirror of the push-constant block of shaders/marching_cubes.comp.
struct MarchingCubesPush {
  std::uint32_t nx, ny, nz;
  std::uint32_t mode;  // 0 classify, 1 generate
  float iso;
  std::uint32_t first;  // first sample of this dispatch
  std::uint32_t count;  // samples in this dispatch
  std::uint32_t pad;
};
static_assert(sizeof(MarchingCubesPush) == 32,
              "must match the push_constant block of marching_cubes.comp");

constexpr std::uint32_t kMarchingCubesGroup = 64;  // local_size_x of marching_cubes.comp
// Table words: num_triangles[256], triangles[256][15], kCubeEdgeCorner[e][0] for 12 edges.
constexpr std::size_t kMcTableWords = 256 + 256 * 15 + 12;

// The checks of geometry/marching_cubes.cpp (check_grid and the non-finite sample scan), with
// the same error kind (InputError) and messages.
void check_mc_grid(const geometry::ScalarGridView& g, float iso) {
  if (g.nx < 0 || g.ny < 0 || g.nz < 0) {
    throw geometry::InputError("marching_cubes: grid size " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                               " has a negative extent; expected nx, ny, nz >= 0");
  }
  if (g.num_values() > 0 && g.values == nullptr) {
    throw geometry::InputError("marching_cubes: grid values are null for a non-empty grid");
  }
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(g.box.origin[a])) {
      throw geometry::InputError(
          "marching_cubes: box origin is not finite; expected finite coordinates");
    }
    if (!(std::isfinite(g.box.spacing[a]) && g.box.spacing[a] > 0)) {
      std::ostringstream s;
      s << "marching_cubes: box spacing along axis " << a << " is " << g.box.spacing[a]
        << "; expected a finite value > 0";
      throw geometry::InputError(s.str());
    }
  }
  if (!std::isfinite(iso)) throw geometry::InputError("marching_cubes: iso value is not finite");
}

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

}  // namespace

struct VulkanBackend::Impl {
  VulkanBackendOptions options;
  VulkanContext context;
  BufferPool pool{context};
  ComputePipeline percentile{context, shaders::kPercentileSpv, 2, sizeof(PercentilePush)};
  ComputePipeline chamfer{context, shaders::kChamferHausdorffSpv, 3, sizeof(ChamferPush)};
  ComputePipeline fit{context, shaders::kFitRotationsSpv, 4, sizeof(FitPush)};
  ComputePipeline mc{context, shaders::kMarchingCubesSpv, 5, sizeof(MarchingCubesPush)};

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
  // One validated grid; see VulkanBackend::marching_cubes.
  geometry::TriMesh marching_cubes_one(const geometry::ScalarGridView& g, float iso);
};

geometry::TriMesh VulkanBackend::Impl::marching_cubes_one(const geometry::ScalarGridView& g,
                                                          float iso) {
  geometry::TriMesh mesh;
  mesh.V.resize(0, 3);
  mesh.F.resize(0, 3);
  if (g.nx < 2 || g.ny < 2 || g.nz < 2) return mesh;
  const std::int64_t N = g.num_values();
  const vk::PhysicalDeviceLimits& limits = context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t count_bytes = 16 * N;  // 4 uint words per sample
  if (count_bytes > range || 4 * N > std::int64_t{0xffffffff}) {
    throw geometry::InputError("marching_cubes: the " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) + " grid needs " +
                               std::to_string(count_bytes) +
                               " bytes of edge and cube counts; the Vulkan backend needs them "
                               "within the device's maxStorageBufferRange of " +
                               std::to_string(range) + " bytes");
  }
  const std::int64_t per_dispatch =
      std::int64_t{limits.maxComputeWorkGroupCount[0]} * kMarchingCubesGroup;

  const vk::DeviceSize values_size = static_cast<vk::DeviceSize>(N) * 4;
  const vk::DeviceSize table_size = kMcTableWords * 4;
  const vk::DeviceSize counts_size = static_cast<vk::DeviceSize>(count_bytes);
  // Buffers (7, within BufferPool::kMaxFree): one upload staging buffer (values + table, later
  // the scanned counts), one readback buffer (counts, later vertices + triangles), and device
  // values, table, counts, vertices, triangles.
  BufferPool::Lease upload =
      pool.acquire(std::max(values_size + table_size, counts_size), MemoryKind::kUpload);
  BufferPool::Lease values_dev = pool.acquire(values_size, MemoryKind::kDevice);
  BufferPool::Lease table_dev = pool.acquire(table_size, MemoryKind::kDevice);
  BufferPool::Lease counts_dev = pool.acquire(counts_size, MemoryKind::kDevice);

  auto* staged = static_cast<char*>(upload->mapped);
  std::memcpy(staged, g.values, values_size);
  {
    const geometry::MarchingCubesTable& t = geometry::marching_cubes_table();
    auto* words = reinterpret_cast<std::uint32_t*>(staged + values_size);
    for (int c = 0; c < 256; ++c) {
      words[c] = t.num_triangles[c];
      for (int e = 0; e < 15; ++e) {
        words[256 + 15 * c + e] = static_cast<std::uint32_t>(std::max<int>(0, t.triangles[c][e]));
      }
    }
    for (int e = 0; e < geometry::kCubeEdges; ++e) {
      words[256 + 256 * 15 + e] = static_cast<std::uint32_t>(geometry::kCubeEdgeCorner[e][0]);
    }
  }

  MarchingCubesPush push{static_cast<std::uint32_t>(g.nx),
                         static_cast<std::uint32_t>(g.ny),
                         static_cast<std::uint32_t>(g.nz),
                         0u,
                         iso,
                         0u,
                         0u,
                         0u};
  auto record_all = [&](const vk::raii::CommandBuffer& cmd, std::uint32_t mode) {
    push.mode = mode;
    for (std::int64_t first = 0; first < N; first += per_dispatch) {
      const std::int64_t n = std::min(per_dispatch, N - first);
      push.first = static_cast<std::uint32_t>(first);
      push.count = static_cast<std::uint32_t>(n);
      mc.record(cmd, push,
                static_cast<std::uint32_t>((n + kMarchingCubesGroup - 1) / kMarchingCubesGroup));
    }
  };

  // (1) classify.
  {
    BufferPool::Lease readback = pool.acquire(counts_size, MemoryKind::kReadback);
    // Mode 0 writes no vertices or triangles, but every binding of the layout needs a buffer.
    BufferPool::Lease unused_v = pool.acquire(16, MemoryKind::kDevice);
    BufferPool::Lease unused_f = pool.acquire(16, MemoryKind::kDevice);
    mc.bind({{&*values_dev, values_size},
             {&*table_dev, table_size},
             {&*counts_dev, counts_size},
             {&*unused_v, 16},
             {&*unused_f, 16}});
    context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      cmd.copyBuffer(*upload->buffer, *values_dev->buffer, vk::BufferCopy(0, 0, values_size));
      cmd.copyBuffer(*upload->buffer, *table_dev->buffer,
                     vk::BufferCopy(values_size, 0, table_size));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      record_all(cmd, 0u);
      memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader,
                     vk::AccessFlagBits::eShaderWrite, vk::PipelineStageFlagBits::eTransfer,
                     vk::AccessFlagBits::eTransferRead);
      cmd.copyBuffer(*counts_dev->buffer, *readback->buffer, vk::BufferCopy(0, 0, counts_size));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    });
    // (2) exclusive scans on the host, into the upload buffer.
    const auto* in = static_cast<const std::uint32_t*>(readback->mapped);
    auto* out = reinterpret_cast<std::uint32_t*>(staged);
    std::int64_t nv = 0, nt = 0;
    for (std::int64_t x = 0; x < 3 * N; ++x) {
      out[x] = static_cast<std::uint32_t>(nv);
      nv += in[x];
    }
    for (std::int64_t x = 3 * N; x < 4 * N; ++x) {
      out[x] = static_cast<std::uint32_t>(nt);
      nt += in[x];
    }
    constexpr std::int64_t kMaxIndex = std::numeric_limits<geometry::Index>::max();
    if (nv > kMaxIndex || nt > kMaxIndex) {
      throw geometry::InputError("marching_cubes: the surface of this " + std::to_string(g.nx) +
                                 "x" + std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                                 " grid has " + std::to_string(nv) + " vertices and " +
                                 std::to_string(nt) +
                                 " triangles, more than the 2^31 - 1 an Index holds");
    }
    mesh.V.resize(nv, 3);
    mesh.F.resize(nt, 3);
  }
  const std::int64_t nv = mesh.V.rows(), nt = mesh.F.rows();
  if (nv == 0 && nt == 0) return mesh;
  const vk::DeviceSize v_size = std::max<vk::DeviceSize>(16, static_cast<vk::DeviceSize>(8 * nv));
  const vk::DeviceSize f_size = std::max<vk::DeviceSize>(16, static_cast<vk::DeviceSize>(12 * nt));
  if (static_cast<std::int64_t>(v_size) > range || static_cast<std::int64_t>(f_size) > range) {
    throw geometry::InputError(
        "marching_cubes: the mesh of this grid exceeds the device's "
        "maxStorageBufferRange of " +
        std::to_string(range) + " bytes on the Vulkan backend");
  }
  // (3) generate.
  BufferPool::Lease v_dev = pool.acquire(v_size, MemoryKind::kDevice);
  BufferPool::Lease f_dev = pool.acquire(f_size, MemoryKind::kDevice);
  BufferPool::Lease readback = pool.acquire(v_size + f_size, MemoryKind::kReadback);
  mc.bind({{&*values_dev, values_size},
           {&*table_dev, table_size},
           {&*counts_dev, counts_size},
           {&*v_dev, v_size},
           {&*f_dev, f_size}});
  context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    cmd.copyBuffer(*upload->buffer, *counts_dev->buffer, vk::BufferCopy(0, 0, counts_size));
    memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                   vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
    record_all(cmd, 1u);
    memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderWrite,
                   vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferRead);
    cmd.copyBuffer(*v_dev->buffer, *readback->buffer, vk::BufferCopy(0, 0, v_size));
    cmd.copyBuffer(*f_dev->buffer, *readback->buffer, vk::BufferCopy(0, v_size, f_size));
    memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                   vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
  });
  const auto* vw = static_cast<const std::uint32_t*>(readback->mapped);
  const std::int64_t ny = g.ny, nz = g.nz;
  const Eigen::RowVector3d& o = g.box.origin;
  const Eigen::RowVector3d& h = g.box.spacing;
  for (std::int64_t v = 0; v < nv; ++v) {
    const std::int64_t slot = vw[2 * v];
    float t;
    std::memcpy(&t, &vw[2 * v + 1], sizeof t);
    const std::int64_t k = slot % nz, rest = slot / nz;
    const int a = static_cast<int>(rest % 3);
    const std::int64_t r = rest / 3;
    double p[3] = {static_cast<double>(r / ny), static_cast<double>(r % ny),
                   static_cast<double>(k)};
    p[a] += static_cast<double>(t);
    for (int c = 0; c < 3; ++c) mesh.V(v, c) = o[c] + h[c] * p[c];
  }
  const auto* fw =
      reinterpret_cast<const std::uint32_t*>(static_cast<const char*>(readback->mapped) + v_size);
  for (std::int64_t f = 0; f < nt; ++f) {
    for (int c = 0; c < 3; ++c) mesh.F(f, c) = static_cast<geometry::Index>(fw[3 * f + c]);
  }
  return mesh;
}

// Directed job 2k is pairs[k].a of A -> pairs[k].b of B, job 2k + 1 the reverse. Both stacks
// are uploaded once per call into one device buffer (A then B) and stay resident; the jobs go in
// chunks bounded by maxComputeWorkGroupCount[0], maxStorageBufferRange (result buffer) and
// kMaxChunkBytes, one submission each. The shader writes each query's float32 min squared
// distance; the host reduces them in double (mean of sqrt, mean of squares, max). Host reduction
// is the simple first version: it reads back one float per query point.
std::vector<geometry::ChamferHausdorff> VulkanBackend::Impl::chamfer_pairs(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  if (pairs.empty()) return {};
  const vk::PhysicalDeviceLimits& limits = context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t na = A.num_points, nb = B.num_points;
  const std::int64_t a_points = A.num_shapes * na, b_points = B.num_shapes * nb;
  const std::int64_t point_bytes = 3 * (a_points + b_points) * std::int64_t{sizeof(float)};
  if (point_bytes > range) {
    throw geometry::InputError("chamfer_hausdorff: the two shape stacks take " +
                               std::to_string(point_bytes) +
                               " bytes, more than the device's maxStorageBufferRange of " +
                               std::to_string(range) + " bytes on the Vulkan backend");
  }
  const std::int64_t n_max = std::max(na, nb);
  const std::int64_t groups_per_job = (n_max + kChamferGroup - 1) / kChamferGroup;
  const std::int64_t max_groups = limits.maxComputeWorkGroupCount[0];
  if (groups_per_job > max_groups || n_max * std::int64_t{sizeof(float)} > range) {
    throw geometry::InputError("chamfer_hausdorff: sets of " + std::to_string(n_max) +
                               " points exceed the device's dispatch limits on the Vulkan "
                               "backend");
  }
  const std::int64_t total_jobs = 2 * static_cast<std::int64_t>(pairs.size());
  const std::int64_t out_cap = std::min(range, kMaxChunkBytes) / std::int64_t{sizeof(float)};
  std::int64_t chunk = std::min<std::int64_t>(
      {total_jobs, max_groups / groups_per_job, std::max<std::int64_t>(1, out_cap / n_max)});
  if (options.max_chamfer_jobs_per_dispatch > 0) {
    chunk = std::min(chunk, options.max_chamfer_jobs_per_dispatch);
  }

  const vk::DeviceSize points_size = static_cast<vk::DeviceSize>(point_bytes);
  const vk::DeviceSize jobs_size = static_cast<vk::DeviceSize>(chunk) * sizeof(ChamferJob);
  const vk::DeviceSize out_size = static_cast<vk::DeviceSize>(chunk * n_max) * sizeof(float);
  BufferPool::Lease points_upload = pool.acquire(points_size, MemoryKind::kUpload);
  BufferPool::Lease points_device = pool.acquire(points_size, MemoryKind::kDevice);
  BufferPool::Lease jobs_upload = pool.acquire(jobs_size, MemoryKind::kUpload);
  BufferPool::Lease jobs_device = pool.acquire(jobs_size, MemoryKind::kDevice);
  BufferPool::Lease out_device = pool.acquire(out_size, MemoryKind::kDevice);
  BufferPool::Lease readback = pool.acquire(out_size, MemoryKind::kReadback);
  chamfer.bind(
      {{&*points_device, points_size}, {&*jobs_device, jobs_size}, {&*out_device, out_size}});
  auto* staged = static_cast<float*>(points_upload->mapped);
  if (a_points > 0) std::memcpy(staged, A.data, 3 * a_points * sizeof(float));
  if (b_points > 0) std::memcpy(staged + 3 * a_points, B.data, 3 * b_points * sizeof(float));

  // Per directed job: sum of distances, sum of squared distances, max distance (double).
  std::vector<geometry::DirectedDistanceSums> sums(static_cast<std::size_t>(total_jobs));
  bool points_copied = false;
  for (std::int64_t first = 0; first < total_jobs; first += chunk) {
    const std::int64_t n = std::min(chunk, total_jobs - first);
    auto* jobs = static_cast<ChamferJob*>(jobs_upload->mapped);
    std::uint32_t out_offset = 0;
    for (std::int64_t k = 0; k < n; ++k) {
      const std::int64_t g = first + k;
      const geometry::ShapePair& p = pairs[static_cast<std::size_t>(g / 2)];
      const std::int64_t a_first = p.a * na, b_first = a_points + p.b * nb;
      ChamferJob& job = jobs[k];
      job = {};
      if (g % 2 == 0) {
        job.query_offset = static_cast<std::uint32_t>(a_first);
        job.query_count = static_cast<std::uint32_t>(na);
        job.target_offset = static_cast<std::uint32_t>(b_first);
        job.target_count = static_cast<std::uint32_t>(nb);
      } else {
        job.query_offset = static_cast<std::uint32_t>(b_first);
        job.query_count = static_cast<std::uint32_t>(nb);
        job.target_offset = static_cast<std::uint32_t>(a_first);
        job.target_count = static_cast<std::uint32_t>(na);
      }
      job.out_offset = out_offset;
      out_offset += job.query_count;
    }
    const vk::DeviceSize n_jobs = static_cast<vk::DeviceSize>(n) * sizeof(ChamferJob);
    const vk::DeviceSize n_out = static_cast<vk::DeviceSize>(out_offset) * sizeof(float);
    const ChamferPush push{static_cast<std::uint32_t>(groups_per_job),
                           static_cast<std::uint32_t>(n), 0u, 0u};
    context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (!points_copied) {
        cmd.copyBuffer(*points_upload->buffer, *points_device->buffer,
                       vk::BufferCopy(0, 0, points_size));
      }
      cmd.copyBuffer(*jobs_upload->buffer, *jobs_device->buffer, vk::BufferCopy(0, 0, n_jobs));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      chamfer.record(cmd, push, static_cast<std::uint32_t>(n * groups_per_job));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader,
                     vk::AccessFlagBits::eShaderWrite, vk::PipelineStageFlagBits::eTransfer,
                     vk::AccessFlagBits::eTransferRead);
      cmd.copyBuffer(*out_device->buffer, *readback->buffer, vk::BufferCopy(0, 0, n_out));
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    });
    points_copied = true;
    const auto* result = static_cast<const float*>(readback->mapped);
    for (std::int64_t k = 0; k < n; ++k) {
      const ChamferJob& job = jobs[k];
      geometry::DirectedDistanceSums& s = sums[static_cast<std::size_t>(first + k)];
      for (std::uint32_t q = 0; q < job.query_count; ++q) {
        const double d2 = result[job.out_offset + q];
        const double d = std::sqrt(d2);
        s.sum += d;
        s.sum_sq += d2;
        s.max = std::max(s.max, d);
      }
      s.count += job.query_count;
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

// One invocation per (pair, vertex) item, item g = pair g / n, vertex g % n. P, the whole Q set
// (one points buffer, P then Q) and the CSR adjacency are uploaded once per call and stay
// resident; the items go in chunks bounded by maxComputeWorkGroupCount[0] * kFitGroup,
// maxStorageBufferRange and kMaxChunkBytes (of the maps output), one submission each.
void VulkanBackend::fit_rotations(const geometry::ShapeStackView& P,
                                  const geometry::ShapeStackView& Q,
                                  const std::vector<geometry::Index>& pairs,
                                  const geometry::Adjacency& adjacency,
                                  const geometry::FitRotationsOptions& options, float* maps,
                                  float* residuals) {
  check_fit_sizes("P", P.num_points, adjacency);
  check_fit_sizes("Q", Q.num_points, adjacency);
  if (static_cast<std::int64_t>(pairs.size()) != P.num_shapes) {
    throw geometry::InputError("fit_rotations: pairs has " + std::to_string(pairs.size()) +
                               " entries, expected one per P shape (" +
                               std::to_string(P.num_shapes) + ")");
  }
  for (std::size_t b = 0; b < pairs.size(); ++b) {
    if (pairs[b] < 0 || pairs[b] >= Q.num_shapes) {
      throw geometry::InputError("fit_rotations: pairs[" + std::to_string(b) +
                                 "] = " + std::to_string(pairs[b]) + ", expected [0, " +
                                 std::to_string(Q.num_shapes) + ")");
    }
  }
  if (!(options.affine_rcond >= 0 && options.affine_rcond < 1)) {
    throw geometry::InputError("fit_rotations: affine_rcond must be in [0, 1)");
  }
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;

  const vk::PhysicalDeviceLimits& limits = impl_->context.limits();
  const std::int64_t range = limits.maxStorageBufferRange;
  const std::int64_t total = P.num_shapes * n;
  const std::int64_t point_bytes =
      3 * (P.num_shapes + Q.num_shapes) * n * std::int64_t{sizeof(float)};
  const std::int64_t topo_bytes =
      4 * static_cast<std::int64_t>(adjacency.offsets.size() + adjacency.neighbors.size() +
                                    pairs.size());
  if (point_bytes > range || topo_bytes > range || total > std::int64_t{0xffffffff}) {
    throw geometry::InputError(
        "fit_rotations: P and the Q set take " + std::to_string(point_bytes) + " bytes, the " +
        "adjacency and pairs " + std::to_string(topo_bytes) + " bytes, over " +
        std::to_string(total) + " (pair, vertex) items; the Vulkan backend needs each buffer " +
        "within the device's maxStorageBufferRange of " + std::to_string(range) +
        " bytes and fewer than 2^32 items");
  }
  const std::int64_t item_bytes = 9 * std::int64_t{sizeof(float)};
  std::int64_t chunk =
      std::min<std::int64_t>({total, std::int64_t{limits.maxComputeWorkGroupCount[0]} * kFitGroup,
                              range / item_bytes, kMaxChunkBytes / item_bytes});
  if (impl_->options.max_fit_items_per_dispatch > 0) {
    chunk = std::min(chunk, impl_->options.max_fit_items_per_dispatch);
  }

  // Buffers: one upload staging buffer (points then topology), points and topology (int32
  // words: CSR offsets | neighbours | pairs) on the device, maps and residuals on the device
  // (a 16-byte placeholder when not asked for) and their readback buffers: at most 7, within
  // BufferPool::kMaxFree so repeated calls reuse them all.
  BufferPool& pool = impl_->pool;
  const std::int64_t nbr_base = static_cast<std::int64_t>(adjacency.offsets.size());
  const std::int64_t pairs_base = nbr_base + static_cast<std::int64_t>(adjacency.neighbors.size());
  const std::int64_t topo_words = pairs_base + static_cast<std::int64_t>(pairs.size());
  const vk::DeviceSize points_size = static_cast<vk::DeviceSize>(point_bytes);
  const vk::DeviceSize topo_size = static_cast<vk::DeviceSize>(topo_words) * 4;
  const vk::DeviceSize maps_size =
      maps ? static_cast<vk::DeviceSize>(chunk * item_bytes) : vk::DeviceSize{16};
  const vk::DeviceSize res_size =
      residuals ? static_cast<vk::DeviceSize>(chunk) * sizeof(float) : vk::DeviceSize{16};
  BufferPool::Lease upload = pool.acquire(points_size + topo_size, MemoryKind::kUpload);
  BufferPool::Lease points_device = pool.acquire(points_size, MemoryKind::kDevice);
  BufferPool::Lease topo_device = pool.acquire(topo_size, MemoryKind::kDevice);
  BufferPool::Lease maps_device = pool.acquire(maps_size, MemoryKind::kDevice);
  BufferPool::Lease res_device = pool.acquire(res_size, MemoryKind::kDevice);
  BufferPool::Lease maps_back, res_back;
  if (maps) maps_back = pool.acquire(maps_size, MemoryKind::kReadback);
  if (residuals) res_back = pool.acquire(res_size, MemoryKind::kReadback);
  impl_->fit.bind({{&*points_device, points_size},
                   {&*topo_device, topo_size},
                   {&*maps_device, maps_size},
                   {&*res_device, res_size}});

  auto* staged = static_cast<char*>(upload->mapped);
  const std::int64_t p_floats = 3 * P.num_shapes * n, q_floats = 3 * Q.num_shapes * n;
  std::memcpy(staged, P.data, static_cast<std::size_t>(p_floats) * sizeof(float));
  if (q_floats > 0) {
    std::memcpy(staged + p_floats * sizeof(float), Q.data,
                static_cast<std::size_t>(q_floats) * sizeof(float));
  }
  auto* topo = reinterpret_cast<std::int32_t*>(staged + points_size);
  static_assert(sizeof(geometry::Index) == 4, "topology words are int32");
  std::memcpy(topo, adjacency.offsets.data(), adjacency.offsets.size() * 4);
  if (!adjacency.neighbors.empty()) {
    std::memcpy(topo + nbr_base, adjacency.neighbors.data(), adjacency.neighbors.size() * 4);
  }
  std::copy(pairs.begin(), pairs.end(), topo + pairs_base);

  std::uint32_t mode = 0;
  if (options.mode == geometry::FitMode::kSimilarity) mode = 1;
  if (options.mode == geometry::FitMode::kAffine) mode = 2;
  const std::uint32_t outputs = (maps ? 1u : 0u) | (residuals ? 2u : 0u);
  bool inputs_copied = false;
  for (std::int64_t first = 0; first < total; first += chunk) {
    const std::int64_t count = std::min(chunk, total - first);
    const FitPush push{static_cast<std::uint32_t>(n),
                       static_cast<std::uint32_t>(P.num_shapes),
                       static_cast<std::uint32_t>(first),
                       static_cast<std::uint32_t>(count),
                       mode,
                       outputs,
                       static_cast<float>(options.affine_rcond),
                       static_cast<std::uint32_t>(nbr_base),
                       static_cast<std::uint32_t>(pairs_base),
                       {0u, 0u, 0u}};
    const vk::DeviceSize n_maps = static_cast<vk::DeviceSize>(count * item_bytes);
    const vk::DeviceSize n_res = static_cast<vk::DeviceSize>(count) * sizeof(float);
    const std::uint32_t groups = static_cast<std::uint32_t>((count + kFitGroup - 1) / kFitGroup);
    impl_->context.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      if (!inputs_copied) {
        cmd.copyBuffer(*upload->buffer, *points_device->buffer, vk::BufferCopy(0, 0, points_size));
        cmd.copyBuffer(*upload->buffer, *topo_device->buffer,
                       vk::BufferCopy(points_size, 0, topo_size));
        memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer,
                       vk::AccessFlagBits::eTransferWrite,
                       vk::PipelineStageFlagBits::eComputeShader, vk::AccessFlagBits::eShaderRead);
      }
      impl_->fit.record(cmd, push, groups);
      memory_barrier(cmd, vk::PipelineStageFlagBits::eComputeShader,
                     vk::AccessFlagBits::eShaderWrite, vk::PipelineStageFlagBits::eTransfer,
                     vk::AccessFlagBits::eTransferRead);
      if (maps) {
        cmd.copyBuffer(*maps_device->buffer, *maps_back->buffer, vk::BufferCopy(0, 0, n_maps));
      }
      if (residuals) {
        cmd.copyBuffer(*res_device->buffer, *res_back->buffer, vk::BufferCopy(0, 0, n_res));
      }
      memory_barrier(cmd, vk::PipelineStageFlagBits::eTransfer, vk::AccessFlagBits::eTransferWrite,
                     vk::PipelineStageFlagBits::eHost, vk::AccessFlagBits::eHostRead);
    });
    inputs_copied = true;
    if (maps) std::memcpy(maps + 9 * first, maps_back->mapped, n_maps);
    if (residuals) std::memcpy(residuals + first, res_back->mapped, n_res);
  }
}

// One grid after another, two submissions each: (1) classify (per edge slot: crossed or not; per
// cube: triangle count), read back; (2) exclusive prefix scans of both arrays on the HOST (this
// slice has no device scan), uploaded again; (3) generate (vertices as (slot, t) at their scanned
// index, triangles at their cube's scanned offset), read back; the host maps (slot, t) through
// the box in double. Positions equal the cpu backend's within ~1e-6 spacing (t in float32); F
// is identical. A grid must fit one dispatch set: 4 * nx * ny * nz words within
// maxStorageBufferRange (no chunking of a single grid's buffers in this slice).
std::vector<geometry::TriMesh> VulkanBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_mc_grid(grids[s], iso);
      check_mc_values(grids[s]);
    } catch (const geometry::InputError& e) {
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  std::vector<geometry::TriMesh> meshes(grids.size());
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      meshes[s] = impl_->marching_cubes_one(grids[s], iso);
    } catch (const geometry::InputError& e) {
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  return meshes;
}

std::vector<geometry::ChamferHausdorff> VulkanBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  // Checks in the order of geometry::chamfer_hausdorff: every reference shape (B), then the
  // pair indices, then the query shapes (A) that some pair uses.
  check_stack(B, "reference collection");
  for (std::int64_t k = 0; k < B.num_shapes; ++k) check_shape(B, k, "reference collection");
  check_stack(A, "query collection");
  std::vector<char> needed(static_cast<std::size_t>(A.num_shapes), 0);
  for (const geometry::ShapePair& p : pairs) {
    if (p.a < 0 || p.a >= A.num_shapes || p.b < 0 || p.b >= B.num_shapes) {
      throw geometry::InputError("shape pair (" + std::to_string(p.a) + ", " + std::to_string(p.b) +
                                 ") out of range: query collection has " +
                                 std::to_string(A.num_shapes) + " shapes, reference collection " +
                                 std::to_string(B.num_shapes));
    }
    needed[static_cast<std::size_t>(p.a)] = 1;
  }
  for (std::int64_t k = 0; k < A.num_shapes; ++k) {
    if (needed[static_cast<std::size_t>(k)]) check_shape(A, k, "query collection");
  }
  return impl_->chamfer_pairs(A, B, pairs);
}

geometry::RowMatrixXd VulkanBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                       const geometry::ShapeStackView& B,
                                                       geometry::ChamferMeasure measure) {
  check_stack(B, "reference collection");
  for (std::int64_t k = 0; k < B.num_shapes; ++k) check_shape(B, k, "reference collection");
  check_stack(A, "query collection");
  for (std::int64_t k = 0; k < A.num_shapes; ++k) check_shape(A, k, "query collection");
  std::vector<geometry::ShapePair> pairs;
  pairs.reserve(static_cast<std::size_t>(A.num_shapes * B.num_shapes));
  for (std::int64_t a = 0; a < A.num_shapes; ++a) {
    for (std::int64_t b = 0; b < B.num_shapes; ++b) {
      pairs.push_back({static_cast<geometry::Index>(a), static_cast<geometry::Index>(b)});
    }
  }
  const std::vector<geometry::ChamferHausdorff> r = impl_->chamfer_pairs(A, B, pairs);
  geometry::RowMatrixXd m(A.num_shapes, B.num_shapes);
  for (std::size_t k = 0; k < r.size(); ++k) {
    m(pairs[k].a, pairs[k].b) = geometry::chamfer_measure(r[k], measure);
  }
  return m;
}

}  // namespace arapd::gpu
