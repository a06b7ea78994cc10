#pragma once
// Host-callable launchers of the CUDA kernels of the cuda backend (gpu/cuda/*.cu), on raw device
// pointers only: no Eigen, no geometry/ types, so nvcc compiles nothing but the kernels. Every
// launcher enqueues work on `stream` and returns without synchronising; it throws
// std::runtime_error naming the kernel when the launch fails (cudaGetLastError). The semantics
// of each kernel are those of its CPU reference in geometry/ (cited per launcher); the host side
// (gpu/cuda/*_host.cpp over gpu/cuda/cuda_context.h) validates arguments, computes ranks and
// sizes, and owns the buffers.

#include <cstdint>

#include <cuda_runtime_api.h>

namespace arapd::gpu::cuda {

// Throws std::runtime_error("cuda: <what>: <error name>: <error string>") unless err is
// cudaSuccess.
void check(cudaError_t err, const char* what);

// Checks that the kernels of this build can run on the current device (cudaFuncGetAttributes:
// fails with cudaErrorNoKernelImageForDevice when CMAKE_CUDA_ARCHITECTURES lacks its
// architecture); throws like check().
void probe_kernels();

// ---- percentile (geometry/kernels/percentile.h)
// ------------------------------------------------------

// out[r] = the (rank + 1)-th smallest of row r of values (rows by cols, row-major) in the order
// -inf < finite < +inf < NaN (all NaNs equal, -0 before +0); a result in the NaN tail is the
// canonical quiet NaN. cols >= 1, rank < cols. One block of kPercentileBlock threads per row.
constexpr int kPercentileBlock = 256;
void launch_percentile(const float* values, std::int64_t rows, std::int64_t cols,
                       std::uint32_t rank, float* out, cudaStream_t stream);

// ---- fit_rotations (geometry/kernels/fit_rotations.h)
// ------------------------------------------------

struct FitRotationsArgs {
  const float* P = nullptr;                 // num_p shapes of n points, xyz float32
  const float* Q = nullptr;                 // the Q set, n points per shape
  const std::int32_t* pairs = nullptr;      // num_p indices into the Q set, each in [0, num_q)
  const std::int32_t* offsets = nullptr;    // CSR offsets, n + 1
  const std::int32_t* neighbors = nullptr;  // CSR neighbours, offsets[n]
  std::int64_t num_p = 0;                   // B
  std::int64_t num_q = 0;                   // T, shapes in the Q set
  std::int64_t n = 0;                       // points per shape
  int mode = 0;                             // 0 rigid, 1 similarity, 2 affine
  float rcond = 1e-5f;                      // affine only
  float* maps = nullptr;                    // null, or num_p * n * 9 floats, row-major per item
  float* residuals = nullptr;               // null, or num_p * n floats
};
// One thread per (pair, vertex) item (a pair index outside [0, num_q) gives NaN maps and
// residuals, never an out-of-bounds read): ring sums, the 3x3 SVD of geometry/kernels/svd3x3.cpp in
// float32 (McAdams et al. 2011: Jacobi sweeps on A^T A with quaternion accumulation, sorting, QR by
// Givens rotations), the map of the mode, and the residual over a second pass of the ring.
void launch_fit_rotations(const FitRotationsArgs& args, cudaStream_t stream);

// Bare rotation fits R_m = argmax_{R in SO(3)} trace(R M_m) for count row-major 3x3 matrices.
void launch_fit_rotations_bare(const float* M, std::int64_t count, float* R, cudaStream_t stream);

// ---- marching_cubes (geometry/kernels/marching_cubes.h)
// ----------------------------------------------

// The case table as plain bytes, uploaded once: num_triangles[256], then triangles[256][15]
// (cube edges, -1 past the case's triangles), then kCubeEdgeCorner[e][0] for the 12 edges.
constexpr int kMcTableBytes = 256 + 256 * 15 + 12;

struct MarchingCubesArgs {
  const float* values = nullptr;        // nx * ny * nz samples, z fastest
  const std::uint8_t* table = nullptr;  // kMcTableBytes on the device
  std::int64_t nx = 0, ny = 0, nz = 0;  // each >= 2
  float iso = 0.0f;
  // 8 N words. Classify writes [0, 3N): per edge slot ((i ny + j) 3 + a) nz + k, 1 when the edge
  // is crossed, and [3N, 4N): per cube, its triangle count; the scan writes the exclusive prefix
  // sums of both parts to [4N, 8N), which generate reads.
  std::uint32_t* counts = nullptr;
  double origin[3] = {0, 0, 0};   // box origin
  double spacing[3] = {1, 1, 1};  // box spacing
  double* V = nullptr;            // #V * 3, row-major (generate only)
  std::int32_t* F = nullptr;      // #F * 3, row-major (generate only)
};
// Classify: writes counts (not scanned), and lowers *first_bad (device; the caller sets it to
// UINT64_MAX) to the linear index of the first NaN or infinite sample, if any.
void launch_marching_cubes_classify(const MarchingCubesArgs& args, std::uint64_t* first_bad,
                                    cudaStream_t stream);
// Exclusive prefix sums (cub::DeviceScan) of counts[0, 3N) and of counts[3N, 4N) into
// counts[4N, 7N) and counts[7N, 8N), and totals[0] = #V, totals[1] = #F (uint64, device).
// temp/temp_bytes: scratch for the scans; call marching_cubes_scan_temp_bytes(N) for the size.
std::size_t marching_cubes_scan_temp_bytes(std::int64_t N);
void launch_marching_cubes_scan(std::uint32_t* counts, std::int64_t N, void* temp,
                                std::size_t temp_bytes, std::uint64_t* totals, cudaStream_t stream);
// Generate: V and F at the scanned indices, positions o + h (p + t e_a) in double exactly as the
// CPU computes them (t = (iso - v0) / (v1 - v0) in double, no fused multiply-adds).
void launch_marching_cubes_generate(const MarchingCubesArgs& args, cudaStream_t stream);

// ---- chamfer_hausdorff (geometry/kernels/chamfer_hausdorff.h)
// ----------------------------------------

// Directed job g of a call: pair k = g / 2 (pair k = (pairs[2k], pairs[2k + 1]), or
// (k / num_b, k % num_b) when pairs is null: all pairs), direction g % 2 (0: A_a -> B_b, 1:
// B_b -> A_a). sums[3 g + {0, 1, 2}] = (sum of NN distances, sum of squared NN distances, max NN
// distance) over the job's query points, in double: nearest neighbours by brute force over
// shared-memory tiles with float32 squared distances, then sqrt and the sums in double.
struct ChamferArgs {
  const float* A = nullptr;             // num_a shapes of na points, xyz float32
  const float* B = nullptr;             // num_b shapes of nb points
  const std::int32_t* pairs = nullptr;  // null (all pairs), or 2 ints (a, b) per pair
  std::int64_t num_a = 0, na = 0;       // na >= 1
  std::int64_t num_b = 0, nb = 0;       // nb >= 1
  std::int64_t num_pairs = 0;           // num_a * num_b when pairs is null
};
constexpr int kChamferBlock = 128;           // threads per block
constexpr int kChamferQueriesPerThread = 2;  // query points each thread keeps in registers
// Scratch doubles needed by launch_chamfer_sums for `jobs_per_launch` jobs (the per-block
// partial sums), and the number of jobs per launch the launcher uses for these sizes.
std::int64_t chamfer_jobs_per_launch(const ChamferArgs& args);
std::int64_t chamfer_scratch_doubles(const ChamferArgs& args);
void launch_chamfer_sums(const ChamferArgs& args, double* scratch, double* sums,
                         cudaStream_t stream);
// out[a * num_b + b] (row-major num_a by num_b, or out[k] per pair when pairs is given) = the
// measure (0 chamfer, 1 chamfer_squared, 2 hausdorff) of pair k from its two jobs' sums, as
// geometry::chamfer_hausdorff_from_sums computes it.
void launch_chamfer_measure(const ChamferArgs& args, const double* sums, int measure, double* out,
                            cudaStream_t stream);

}  // namespace arapd::gpu::cuda
