#include "learn/common/torch_threads.h"

#include <dlfcn.h>
#include <malloc.h>

#include <algorithm>
#include <thread>

#include <torch/torch.h>
#include <Eigen/Core>

namespace arapd::learn {

void keep_freed_memory() {
  static const bool done = [] {
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    return true;
  }();
  (void)done;
}

int set_torch_threads(int threads) {
  keep_freed_memory();
  const int count =
      threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  torch::set_num_threads(count);
  // OpenBLAS (behind libblas.so.3 when libopenblas0-openmp is installed) otherwise threads every
  // product over all cores on its own, on top of LibTorch's threads; its skinny products (24000 x
  // 16 times 16 x 16 in a Chebyshev layer) then run ~1.4x slower. Looked up at run time: the
  // reference BLAS has no such symbol.
  using SetThreads = void (*)(int);
  if (auto set_blas = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")))
    set_blas(count);
  Eigen::setNbThreads(count);  // the sparse products of learn/common/tensor_convert.h
  return count;
}

}  // namespace arapd::learn
