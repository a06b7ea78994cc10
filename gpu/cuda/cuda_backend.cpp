#include "gpu/cuda/cuda_backend.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include <cuda_runtime_api.h>

#include "geometry/core/error.h"
#include "geometry/kernels/marching_cubes_table.h"
#include "gpu/argument_checks.h"
#include "gpu/cuda/kernels.h"

namespace arapd::gpu {
namespace {

using cuda::check;

// ---- argument checks: those of geometry/ (and of gpu/vulkan/vulkan_backend.cpp), same error kind
// (InputError) and messages, so every backend rejects the same inputs the same way.

void check_percentile_args(std::int64_t rows, std::int64_t cols, double p) {
  if (!(p >= 0.0 && p <= 100.0)) {
    throw geometry::InputError("percentile: p = " + std::to_string(p) + ", expected [0, 100]");
  }
  if (rows > 0 && cols < 1) {
    throw geometry::InputError("percentile: rows have " + std::to_string(cols) +
                               " values, expected at least 1");
  }
}

// The 0-based nearest rank, exactly as geometry/kernels/percentile.cpp computes k.
std::uint32_t percentile_rank(std::int64_t cols, double p) {
  if (cols > std::int64_t{0xffffffff}) {
    throw geometry::InputError("percentile: rows of " + std::to_string(cols) +
                               " values exceed the cuda backend's 2^32 - 1");
  }
  const double exact = p * static_cast<double>(cols) / 100.0;
  std::int64_t k = static_cast<std::int64_t>(std::ceil(exact - 1e-9 * std::max(1.0, exact)));
  k = std::clamp<std::int64_t>(k, 1, cols);
  return static_cast<std::uint32_t>(k - 1);
}

int fit_mode(geometry::FitMode mode) {
  switch (mode) {
    case geometry::FitMode::kRigid:
      return 0;
    case geometry::FitMode::kSimilarity:
      return 1;
    case geometry::FitMode::kAffine:
      return 2;
  }
  throw std::invalid_argument("fit_rotations: invalid FitMode");
}

// The measure argument of cuda::launch_chamfer_measure (gpu/cuda/kernels.h).
int measure_code(geometry::ChamferMeasure measure) {
  switch (measure) {
    case geometry::ChamferMeasure::kChamfer:
      return 0;
    case geometry::ChamferMeasure::kChamferSquared:
      return 1;
    case geometry::ChamferMeasure::kHausdorff:
      return 2;
  }
  throw std::invalid_argument("chamfer_hausdorff: invalid ChamferMeasure");
}

// The message of geometry/kernels/marching_cubes.cpp for the first non-finite sample (linear index
// s).
[[noreturn]] void throw_mc_value(const geometry::ScalarGridView& g, std::int64_t s) {
  const std::int64_t k = s % g.nz, r = s / g.nz;
  std::ostringstream m;
  m << "marching_cubes: grid value [" << r / g.ny << ", " << r % g.ny << ", " << k << "] of the "
    << g.nx << "x" << g.ny << "x" << g.nz << " grid is " << g.values[s]
    << "; expected a finite float";
  throw geometry::InputError(m.str());
}

// Restores the caller's current device when a call is done.
class DeviceGuard {
 public:
  explicit DeviceGuard(int device) {
    check(cudaGetDevice(&previous_), "cudaGetDevice");
    if (previous_ != device) check(cudaSetDevice(device), "cudaSetDevice");
  }
  ~DeviceGuard() { cudaSetDevice(previous_); }
  DeviceGuard(const DeviceGuard&) = delete;
  DeviceGuard& operator=(const DeviceGuard&) = delete;

 private:
  int previous_ = 0;
};

// One growable device allocation; the pool's slots.
struct DeviceBuffer {
  void* ptr = nullptr;
  std::size_t bytes = 0;
};

[[noreturn]] void throw_no_device(const std::string& why) {
  throw std::runtime_error("no usable CUDA device (" + why + ")");
}

}  // namespace

struct CudaBackend::Impl {
  // What each pool slot holds; a call uses each slot at most once.
  enum Slot {
    kIn,         // percentile values; fit P; marching cubes values; chamfer A
    kIn2,        // fit Q; chamfer B
    kPairs,      // fit pairs; chamfer pairs
    kOut,        // percentile out; fit maps; marching cubes V; chamfer sums
    kOut2,       // fit residuals; marching cubes F; chamfer measure
    kScratch,    // marching cubes counts; chamfer partials
    kScratch2,   // marching cubes scan temporary storage
    kTotals,     // marching cubes totals (3 uint64)
    kOffsets,    // cached CSR offsets
    kNeighbors,  // cached CSR neighbours
    kTable,      // marching cubes case table (uploaded once)
    kNumSlots
  };

  int device = 0;
  cudaDeviceProp props{};
  cudaStream_t stream = nullptr;
  DeviceBuffer slots[kNumSlots];
  std::int64_t allocations = 0;
  // The adjacency whose CSR arrays sit in kOffsets / kNeighbors.
  geometry::Adjacency cached_adjacency;
  bool adjacency_cached = false;

  explicit Impl(int requested) {
    int count = 0;
    const cudaError_t err = cudaGetDeviceCount(&count);
    if (err != cudaSuccess) {
      cudaGetLastError();  // clear the sticky error
      throw_no_device(std::string("cudaGetDeviceCount: ") + cudaGetErrorString(err));
    }
    if (count == 0) throw_no_device("the driver reports no CUDA device");
    device = requested;
    if (device < 0) {
      device = 0;
      const char* env = std::getenv("ARAPD_CUDA_DEVICE");
      if (env != nullptr && *env != '\0') {
        char* end = nullptr;
        const long v = std::strtol(env, &end, 10);
        if (end == env || *end != '\0' || v < 0) {
          throw_no_device(std::string("ARAPD_CUDA_DEVICE=") + env + " is not a device index");
        }
        device = static_cast<int>(v);
      }
    }
    if (device >= count) {
      throw_no_device("device " + std::to_string(device) + " asked for, " + std::to_string(count) +
                      " present");
    }
    check(cudaGetDeviceProperties(&props, device), "cudaGetDeviceProperties");
    DeviceGuard guard(device);
    try {
      cuda::probe_kernels();
    } catch (const std::runtime_error& e) {
      throw_no_device(std::string(props.name) + ", sm_" + std::to_string(props.major) +
                      std::to_string(props.minor) + ": " + e.what() +
                      "; rebuild with CMAKE_CUDA_ARCHITECTURES including " +
                      std::to_string(props.major) + std::to_string(props.minor));
    }
    check(cudaStreamCreate(&stream), "cudaStreamCreate");
    try {
      upload_table();
    } catch (...) {  // the destructor does not run for a constructor that throws
      for (DeviceBuffer& b : slots) {
        if (b.ptr != nullptr) cudaFree(b.ptr);
      }
      cudaStreamDestroy(stream);
      throw;
    }
  }

  // The marching cubes case table, as the bytes gpu/cuda/kernels.h describes.
  void upload_table() {
    const geometry::MarchingCubesTable& t = geometry::marching_cubes_table();
    std::uint8_t table[cuda::kMcTableBytes];
    for (int c = 0; c < 256; ++c) {
      table[c] = t.num_triangles[c];
      for (int e = 0; e < 15; ++e)
        table[256 + 15 * c + e] = static_cast<std::uint8_t>(t.triangles[c][e]);
    }
    for (int e = 0; e < geometry::kCubeEdges; ++e) {
      table[256 + 256 * 15 + e] = static_cast<std::uint8_t>(geometry::kCubeEdgeCorner[e][0]);
    }
    upload(kTable, table, sizeof table);
    sync("marching cubes table upload");
  }

  ~Impl() {
    // Frees on this backend's device, then gives the caller its current device back.
    int previous = device;
    cudaGetDevice(&previous);
    cudaSetDevice(device);
    for (DeviceBuffer& b : slots) {
      if (b.ptr != nullptr) cudaFree(b.ptr);
    }
    if (stream != nullptr) cudaStreamDestroy(stream);
    cudaSetDevice(previous);
  }

  // The device memory of `slot`, at least `bytes` (>= 1) long; reallocated only when it grows.
  // Waits for the stream before freeing, since earlier work may still use the old memory.
  void* buffer(Slot slot, std::size_t bytes) {
    DeviceBuffer& b = slots[slot];
    bytes = std::max<std::size_t>(bytes, 16);
    if (b.bytes >= bytes) return b.ptr;
    if (b.ptr != nullptr) {
      check(cudaStreamSynchronize(stream), "cudaStreamSynchronize before reallocation");
      check(cudaFree(b.ptr), "cudaFree");
      b = {};
    }
    const cudaError_t err = cudaMalloc(&b.ptr, bytes);
    if (err != cudaSuccess) {
      cudaGetLastError();
      b = {};
      throw std::runtime_error("cuda: cudaMalloc of " + std::to_string(bytes) + " bytes on " +
                               props.name + ": " + cudaGetErrorString(err));
    }
    b.bytes = bytes;
    ++allocations;
    return b.ptr;
  }

  template <typename T>
  T* buffer_as(Slot slot, std::size_t count) {
    return static_cast<T*>(buffer(slot, count * sizeof(T)));
  }

  void* upload(Slot slot, const void* host, std::size_t bytes) {
    void* d = buffer(slot, bytes);
    if (bytes > 0) {
      check(cudaMemcpyAsync(d, host, bytes, cudaMemcpyHostToDevice, stream), "upload");
    }
    return d;
  }

  void download(void* host, const void* device_ptr, std::size_t bytes) {
    if (bytes > 0) {
      check(cudaMemcpyAsync(host, device_ptr, bytes, cudaMemcpyDeviceToHost, stream), "download");
    }
  }

  void sync(const char* what) { check(cudaStreamSynchronize(stream), what); }

  cudaStream_t stream_of(void* s) const {
    return s != nullptr ? static_cast<cudaStream_t>(s) : stream;
  }

  // The CSR arrays of `adjacency` on the device, uploaded only when it differs from the cached one.
  void use_adjacency(const geometry::Adjacency& adjacency, cudaStream_t s,
                     const std::int32_t** offsets, const std::int32_t** neighbors) {
    static_assert(sizeof(geometry::Index) == sizeof(std::int32_t), "CSR words are int32");
    if (!adjacency_cached || cached_adjacency.offsets != adjacency.offsets ||
        cached_adjacency.neighbors != adjacency.neighbors) {
      adjacency_cached = false;
      void* o = buffer(kOffsets, adjacency.offsets.size() * sizeof(std::int32_t));
      void* n = buffer(kNeighbors, adjacency.neighbors.size() * sizeof(std::int32_t));
      check(cudaMemcpyAsync(o, adjacency.offsets.data(),
                            adjacency.offsets.size() * sizeof(std::int32_t), cudaMemcpyHostToDevice,
                            s),
            "adjacency upload");
      if (!adjacency.neighbors.empty()) {
        check(cudaMemcpyAsync(n, adjacency.neighbors.data(),
                              adjacency.neighbors.size() * sizeof(std::int32_t),
                              cudaMemcpyHostToDevice, s),
              "adjacency upload");
      }
      // Pageable copies are staged before cudaMemcpyAsync returns, so the host copy below may
      // change afterwards without affecting the device.
      cached_adjacency = adjacency;
      adjacency_cached = true;
    }
    *offsets = static_cast<const std::int32_t*>(slots[kOffsets].ptr);
    *neighbors = static_cast<const std::int32_t*>(slots[kNeighbors].ptr);
  }

  // Sizes checked; the fit kernel on device pointers.
  void fit(const float* P, std::int64_t num_p, const float* Q, std::int64_t num_q, std::int64_t n,
           const std::int32_t* pairs, const geometry::Adjacency& adjacency,
           const geometry::FitRotationsOptions& options, float* maps, float* residuals,
           cudaStream_t s) {
    cuda::FitRotationsArgs a;
    use_adjacency(adjacency, s, &a.offsets, &a.neighbors);
    a.P = P;
    a.Q = Q;
    a.pairs = pairs;
    a.num_p = num_p;
    a.num_q = num_q;
    a.n = n;
    a.mode = fit_mode(options.mode);
    a.rcond = static_cast<float>(options.affine_rcond);
    a.maps = maps;
    a.residuals = residuals;
    cuda::launch_fit_rotations(a, s);
  }

  // Directed sums of every pair (3 doubles per job, 2 jobs per pair) into kOut; A and B device.
  double* chamfer_sums(cuda::ChamferArgs& a, cudaStream_t s) {
    double* scratch = buffer_as<double>(kScratch, cuda::chamfer_scratch_doubles(a));
    double* sums = buffer_as<double>(kOut, 6 * a.num_pairs);
    cuda::launch_chamfer_sums(a, scratch, sums, s);
    return sums;
  }

  geometry::TriMesh marching_cubes_one(const geometry::ScalarGridView& g, float iso);
  geometry::RowMatrixXd chamfer_matrix_of_one(const geometry::ShapeStackView& A,
                                              geometry::ChamferMeasure measure);
  std::vector<geometry::ChamferHausdorff> chamfer_pairs(
      const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
      const std::vector<geometry::ShapePair>& pairs);
};

// One validated grid: upload, classify (also finding the first non-finite sample), scan, read
// back the totals (the one read-back before the end), generate, download V and F.
geometry::TriMesh CudaBackend::Impl::marching_cubes_one(const geometry::ScalarGridView& g,
                                                        float iso) {
  geometry::TriMesh mesh;
  mesh.V.resize(0, 3);
  mesh.F.resize(0, 3);
  const std::int64_t N = g.num_values();
  if (g.nx < 2 || g.ny < 2 || g.nz < 2) {
    // No cubes; the values still have to be finite, as on the CPU.
    for (std::int64_t s = 0; s < N; ++s) {
      if (!std::isfinite(g.values[s])) throw_mc_value(g, s);
    }
    return mesh;
  }
  // Triangle counts per cube are <= 5, so 5 N bounds the scanned totals held in uint32.
  if (5 * N > std::int64_t{0xffffffff}) {
    throw geometry::InputError("marching_cubes: the " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                               " grid is too large for the cuda backend (5 nx ny nz must stay "
                               "below 2^32)");
  }
  cuda::MarchingCubesArgs a;
  a.values = static_cast<const float*>(upload(kIn, g.values, N * sizeof(float)));
  a.table = static_cast<const std::uint8_t*>(slots[kTable].ptr);
  a.nx = g.nx;
  a.ny = g.ny;
  a.nz = g.nz;
  a.iso = iso;
  a.counts = buffer_as<std::uint32_t>(kScratch, 8 * N);
  for (int c = 0; c < 3; ++c) {
    a.origin[c] = g.box.origin[c];
    a.spacing[c] = g.box.spacing[c];
  }
  const std::size_t temp_bytes = cuda::marching_cubes_scan_temp_bytes(N);
  void* temp = buffer(kScratch2, temp_bytes);
  auto* totals = buffer_as<std::uint64_t>(kTotals, 3);
  // totals[2]: first non-finite sample, UINT64_MAX when none.
  check(cudaMemsetAsync(totals, 0xff, 3 * sizeof(std::uint64_t), stream), "cudaMemsetAsync");
  cuda::launch_marching_cubes_classify(a, totals + 2, stream);
  cuda::launch_marching_cubes_scan(a.counts, N, temp, temp_bytes, totals, stream);
  std::uint64_t host_totals[3];
  download(host_totals, totals, sizeof host_totals);
  sync("marching_cubes classify and scan");
  if (host_totals[2] != std::numeric_limits<std::uint64_t>::max()) {
    throw_mc_value(g, static_cast<std::int64_t>(host_totals[2]));
  }
  const std::uint64_t nv = host_totals[0], nt = host_totals[1];
  constexpr std::uint64_t kMaxIndex = std::numeric_limits<geometry::Index>::max();
  if (nv > kMaxIndex || nt > kMaxIndex) {
    throw geometry::InputError("marching_cubes: the surface of this " + std::to_string(g.nx) + "x" +
                               std::to_string(g.ny) + "x" + std::to_string(g.nz) + " grid has " +
                               std::to_string(nv) + " vertices and " + std::to_string(nt) +
                               " triangles, more than the 2^31 - 1 an Index holds");
  }
  mesh.V.resize(static_cast<Eigen::Index>(nv), 3);
  mesh.F.resize(static_cast<Eigen::Index>(nt), 3);
  if (nv == 0 && nt == 0) return mesh;
  a.V = buffer_as<double>(kOut, 3 * nv);
  a.F = buffer_as<std::int32_t>(kOut2, 3 * nt);
  cuda::launch_marching_cubes_generate(a, stream);
  download(mesh.V.data(), a.V, 3 * nv * sizeof(double));
  download(mesh.F.data(), a.F, 3 * nt * sizeof(std::int32_t));
  sync("marching_cubes generate");
  return mesh;
}

// The all-pairs matrix of one collection against itself: only the pairs a < b on the device (half
// the work; the collection uploaded once and read as both sides), their measures downloaded
// and mirrored; the diagonal is 0, as geometry::ChamferHausdorffSolver::solve(measure) has it.
geometry::RowMatrixXd CudaBackend::Impl::chamfer_matrix_of_one(const geometry::ShapeStackView& A,
                                                               geometry::ChamferMeasure measure) {
  geometry::RowMatrixXd m = geometry::RowMatrixXd::Zero(A.num_shapes, A.num_shapes);
  const std::vector<geometry::ShapePair> pairs = all_pairs(A, A);
  if (pairs.empty()) return m;
  cuda::ChamferArgs a;
  a.A = static_cast<const float*>(
      upload(kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  a.B = a.A;
  std::vector<std::int32_t> flat(2 * pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    flat[2 * k] = pairs[k].a;
    flat[2 * k + 1] = pairs[k].b;
  }
  a.pairs = static_cast<const std::int32_t*>(
      upload(kPairs, flat.data(), flat.size() * sizeof(std::int32_t)));
  a.num_a = a.num_b = A.num_shapes;
  a.na = a.nb = A.num_points;
  a.num_pairs = static_cast<std::int64_t>(pairs.size());
  const double* sums = chamfer_sums(a, stream);
  double* d_out = buffer_as<double>(kOut2, pairs.size());
  cuda::launch_chamfer_measure(a, sums, measure_code(measure), d_out, stream);
  std::vector<double> v(pairs.size());
  download(v.data(), d_out, v.size() * sizeof(double));
  sync("chamfer_hausdorff (all pairs of one collection)");
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    m(pairs[k].a, pairs[k].b) = m(pairs[k].b, pairs[k].a) = v[k];
  }
  return m;
}

// Both stacks uploaded once, every pair's two directed jobs on the device (sums in double),
// 6 doubles per pair downloaded, the measures formed on the host as on the CPU.
std::vector<geometry::ChamferHausdorff> CudaBackend::Impl::chamfer_pairs(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  if (pairs.empty()) return {};
  cuda::ChamferArgs a;
  a.A = static_cast<const float*>(
      upload(kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  a.B = static_cast<const float*>(
      upload(kIn2, B.data, static_cast<std::size_t>(3 * B.num_shapes * B.num_points) * 4));
  std::vector<std::int32_t> flat(2 * pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    flat[2 * k] = pairs[k].a;
    flat[2 * k + 1] = pairs[k].b;
  }
  a.pairs = static_cast<const std::int32_t*>(
      upload(kPairs, flat.data(), flat.size() * sizeof(std::int32_t)));
  a.num_a = A.num_shapes;
  a.na = A.num_points;
  a.num_b = B.num_shapes;
  a.nb = B.num_points;
  a.num_pairs = static_cast<std::int64_t>(pairs.size());
  const double* sums = chamfer_sums(a, stream);
  std::vector<double> host(6 * pairs.size());
  download(host.data(), sums, host.size() * sizeof(double));
  sync("chamfer_hausdorff");
  std::vector<geometry::ChamferHausdorff> out(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const double* s = host.data() + 6 * k;
    geometry::DirectedDistanceSums ab, ba;
    ab.sum = s[0];
    ab.sum_sq = s[1];
    ab.max = s[2];
    ab.count = static_cast<std::size_t>(A.num_points);
    ba.sum = s[3];
    ba.sum_sq = s[4];
    ba.max = s[5];
    ba.count = static_cast<std::size_t>(B.num_points);
    out[k] = geometry::chamfer_hausdorff_from_sums(ab, ba);
  }
  return out;
}

CudaBackend::CudaBackend(int device) : impl_(std::make_unique<Impl>(device)) {}

CudaBackend::~CudaBackend() = default;

std::string CudaBackend::device_name() const {
  std::ostringstream s;
  s.precision(3);
  s << impl_->props.name << " (CUDA device " << impl_->device << ", sm_" << impl_->props.major
    << impl_->props.minor << ", " << static_cast<double>(impl_->props.totalGlobalMem) / (1 << 30)
    << " GiB)";
  return s.str();
}

std::int64_t CudaBackend::device_allocations() const {
  return impl_->allocations;
}

int CudaBackend::device() const {
  return impl_->device;
}

void CudaBackend::percentile(const float* values, std::int64_t rows, std::int64_t cols, double p,
                             float* out) {
  check_percentile_args(rows, cols, p);
  if (rows <= 0) return;
  const std::uint32_t rank = percentile_rank(cols, p);
  DeviceGuard guard(impl_->device);
  const auto* d_values = static_cast<const float*>(
      impl_->upload(Impl::kIn, values, static_cast<std::size_t>(rows * cols) * sizeof(float)));
  float* d_out = impl_->buffer_as<float>(Impl::kOut, static_cast<std::size_t>(rows));
  cuda::launch_percentile(d_values, rows, cols, rank, d_out, impl_->stream);
  impl_->download(out, d_out, static_cast<std::size_t>(rows) * sizeof(float));
  impl_->sync("percentile");
}

void CudaBackend::fit_rotations(const geometry::ShapeStackView& P,
                                const geometry::ShapeStackView& Q,
                                const std::vector<geometry::Index>& pairs,
                                const geometry::Adjacency& adjacency,
                                const geometry::FitRotationsOptions& options, float* maps,
                                float* residuals) {
  check_fit_args(P, Q, pairs, adjacency, options);
  const std::int64_t n = P.num_points;
  if (n == 0 || P.num_shapes == 0 || (!maps && !residuals)) return;
  DeviceGuard guard(impl_->device);
  const std::int64_t items = P.num_shapes * n;
  const auto* d_P = static_cast<const float*>(
      impl_->upload(Impl::kIn, P.data, static_cast<std::size_t>(3 * items) * sizeof(float)));
  const auto* d_Q = static_cast<const float*>(impl_->upload(
      Impl::kIn2, Q.data, static_cast<std::size_t>(3 * Q.num_shapes * n) * sizeof(float)));
  const auto* d_pairs = static_cast<const std::int32_t*>(
      impl_->upload(Impl::kPairs, pairs.data(), pairs.size() * sizeof(std::int32_t)));
  float* d_maps = maps ? impl_->buffer_as<float>(Impl::kOut, 9 * items) : nullptr;
  float* d_res = residuals ? impl_->buffer_as<float>(Impl::kOut2, items) : nullptr;
  impl_->fit(d_P, P.num_shapes, d_Q, Q.num_shapes, n, d_pairs, adjacency, options, d_maps, d_res,
             impl_->stream);
  if (maps) impl_->download(maps, d_maps, 9 * items * sizeof(float));
  if (residuals) impl_->download(residuals, d_res, items * sizeof(float));
  impl_->sync("fit_rotations");
}

std::vector<geometry::TriMesh> CudaBackend::marching_cubes(
    const std::vector<geometry::ScalarGridView>& grids, float iso) {
  // The box, size and iso checks on the host for every grid first; the values are checked on
  // the device by classify. Where grid s fails a host check, an earlier grid with a non-finite
  // value is reported instead (checked on the host then), which is the cpu backend's order.
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_mc_grid(grids[s], iso);
    } catch (const geometry::InputError& e) {
      for (std::size_t t = 0; t < s; ++t) {
        const geometry::ScalarGridView& g = grids[t];
        for (std::int64_t x = 0; x < g.num_values(); ++x) {
          if (std::isfinite(g.values[x])) continue;
          try {
            throw_mc_value(g, x);
          } catch (const geometry::InputError& v) {
            throw geometry::InputError("grid " + std::to_string(t) + ": " + v.what());
          }
        }
      }
      throw geometry::InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  DeviceGuard guard(impl_->device);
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

std::vector<geometry::ChamferHausdorff> CudaBackend::chamfer_hausdorff(
    const geometry::ShapeStackView& A, const geometry::ShapeStackView& B,
    const std::vector<geometry::ShapePair>& pairs) {
  check_chamfer_pairs(A, B, pairs);
  DeviceGuard guard(impl_->device);
  return impl_->chamfer_pairs(A, B, pairs);
}

geometry::RowMatrixXd CudaBackend::chamfer_hausdorff(const geometry::ShapeStackView& A,
                                                     const geometry::ShapeStackView& B,
                                                     geometry::ChamferMeasure measure) {
  check_chamfer_all(A, B);
  geometry::RowMatrixXd m(A.num_shapes, B.num_shapes);
  if (m.size() == 0) return m;
  DeviceGuard guard(impl_->device);
  if (same_collection(A, B)) return impl_->chamfer_matrix_of_one(A, measure);
  const auto* d_A = static_cast<const float*>(impl_->upload(
      Impl::kIn, A.data, static_cast<std::size_t>(3 * A.num_shapes * A.num_points) * 4));
  const auto* d_B = static_cast<const float*>(impl_->upload(
      Impl::kIn2, B.data, static_cast<std::size_t>(3 * B.num_shapes * B.num_points) * 4));
  double* d_out = impl_->buffer_as<double>(Impl::kOut2, static_cast<std::size_t>(m.size()));
  chamfer_cost_matrix_device(d_A, A.num_shapes, A.num_points, d_B, B.num_shapes, B.num_points,
                             measure, d_out, impl_->stream);
  impl_->download(m.data(), d_out, static_cast<std::size_t>(m.size()) * sizeof(double));
  impl_->sync("chamfer_hausdorff (all pairs)");
  return m;
}

void CudaBackend::percentile_device(const float* values, std::int64_t rows, std::int64_t cols,
                                    double p, float* out, void* stream) {
  check_percentile_args(rows, cols, p);
  if (rows <= 0) return;
  if (values == nullptr || out == nullptr) {
    throw geometry::InputError("percentile_device: null device pointer");
  }
  const std::uint32_t rank = percentile_rank(cols, p);
  DeviceGuard guard(impl_->device);
  const cudaStream_t s = impl_->stream_of(stream);
  cuda::launch_percentile(values, rows, cols, rank, out, s);
  check(cudaStreamSynchronize(s), "percentile_device");
}

void CudaBackend::fit_rotations_device(const float* P, std::int64_t num_p, const float* Q,
                                       std::int64_t num_q, std::int64_t n,
                                       const std::int32_t* pairs,
                                       const geometry::Adjacency& adjacency,
                                       const geometry::FitRotationsOptions& options, float* maps,
                                       float* residuals, void* stream) {
  check_fit_sizes("P", n, adjacency);
  check_fit_options(options);
  if (num_p < 0 || num_q < 0) throw geometry::InputError("fit_rotations: negative shape count");
  if (n == 0 || num_p == 0 || (!maps && !residuals)) return;
  if (P == nullptr || Q == nullptr || pairs == nullptr || num_q == 0) {
    throw geometry::InputError("fit_rotations_device: null device pointer or empty Q set");
  }
  DeviceGuard guard(impl_->device);
  const cudaStream_t s = impl_->stream_of(stream);
  impl_->fit(P, num_p, Q, num_q, n, pairs, adjacency, options, maps, residuals, s);
  check(cudaStreamSynchronize(s), "fit_rotations_device");
}

void CudaBackend::fit_rotations_bare_device(const float* M, std::int64_t count, float* R,
                                            void* stream) {
  if (count <= 0) return;
  if (M == nullptr || R == nullptr) {
    throw geometry::InputError("fit_rotations_bare_device: null device pointer");
  }
  DeviceGuard guard(impl_->device);
  const cudaStream_t s = impl_->stream_of(stream);
  cuda::launch_fit_rotations_bare(M, count, R, s);
  check(cudaStreamSynchronize(s), "fit_rotations_bare_device");
}

void CudaBackend::chamfer_cost_matrix_device(const float* A, std::int64_t num_a, std::int64_t na,
                                             const float* B, std::int64_t num_b, std::int64_t nb,
                                             geometry::ChamferMeasure measure, double* out,
                                             void* stream) {
  if (num_a < 0 || num_b < 0) {
    throw geometry::InputError("chamfer_cost_matrix_device: negative shape count");
  }
  if (num_a == 0 || num_b == 0) return;
  if (na < 1 || nb < 1) {
    throw geometry::InputError(
        "chamfer_cost_matrix_device: empty point set (expected at least one point)");
  }
  if (A == nullptr || B == nullptr || out == nullptr) {
    throw geometry::InputError("chamfer_cost_matrix_device: null device pointer");
  }
  const int m = measure_code(measure);
  DeviceGuard guard(impl_->device);
  const cudaStream_t s = impl_->stream_of(stream);
  cuda::ChamferArgs a;
  a.A = A;
  a.B = B;
  a.num_a = num_a;
  a.na = na;
  a.num_b = num_b;
  a.nb = nb;
  a.num_pairs = num_a * num_b;
  const double* sums = impl_->chamfer_sums(a, s);
  cuda::launch_chamfer_measure(a, sums, m, out, s);
  check(cudaStreamSynchronize(s), "chamfer_cost_matrix_device");
}

std::vector<CudaDeviceInfo> list_cuda_devices(std::string* why) {
  std::vector<CudaDeviceInfo> out;
  int count = 0;
  const cudaError_t err = cudaGetDeviceCount(&count);
  if (err != cudaSuccess) {
    cudaGetLastError();
    if (why) *why = std::string("cudaGetDeviceCount: ") + cudaGetErrorString(err);
    return out;
  }
  if (count == 0 && why) *why = "the driver reports no CUDA device";
  for (int d = 0; d < count; ++d) {
    cudaDeviceProp p{};
    if (cudaGetDeviceProperties(&p, d) != cudaSuccess) {
      cudaGetLastError();
      continue;
    }
    out.push_back({d, p.name, p.major, p.minor, static_cast<std::int64_t>(p.totalGlobalMem)});
  }
  return out;
}

}  // namespace arapd::gpu
