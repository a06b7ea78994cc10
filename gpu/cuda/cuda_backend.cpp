#include "gpu/cuda/cuda_backend.h"

#include <sstream>
#include <string>

#include "gpu/cuda/cuda_context.h"

// The kernel families' entry points are in gpu/cuda/percentile_host.cpp, fit_rotations_host.cpp,
// marching_cubes_host.cpp and chamfer_host.cpp.

namespace arapd::gpu {

CudaBackend::CudaBackend(int device) : context_(std::make_unique<CudaContext>(device)) {}

CudaBackend::~CudaBackend() = default;

std::string CudaBackend::device_name() const {
  std::ostringstream s;
  s.precision(3);
  s << context_->props.name << " (CUDA device " << context_->device << ", sm_"
    << context_->props.major << context_->props.minor << ", "
    << static_cast<double>(context_->props.totalGlobalMem) / (1 << 30) << " GiB)";
  return s.str();
}

std::int64_t CudaBackend::device_allocations() const {
  return context_->allocations;
}

int CudaBackend::device() const {
  return context_->device;
}

}  // namespace arapd::gpu
