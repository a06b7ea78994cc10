// CPU emulation of the CUDA built-ins used by gpu/cuda/*.cu, for scripts/cuda-emulation/run.py
// (a logic check of the kernels where no GPU exists; see run.py for what it cannot find).
#pragma once
#include <cuda_runtime_api.h>
#include <vector_functions.h>
#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

// The CUDA headers define these for nvcc's host pass; here they become plain C++.
#undef __global__
#undef __device__
#undef __host__
#undef __forceinline__
#undef __shared__
#undef __launch_bounds__
#define __global__
#define __device__
#define __host__
#define __forceinline__ inline
#define __launch_bounds__(x)
#define __shared__ static

inline thread_local uint3 threadIdx;
inline thread_local uint3 blockIdx;
inline dim3 blockDim;
inline dim3 gridDim;

template <class T>
inline T __ldg(const T* p) {
  return *p;
}
inline int __clz(unsigned x) {
  return x == 0 ? 32 : __builtin_clz(x);
}
inline float __int_as_float(int i) {
  float f;
  std::memcpy(&f, &i, 4);
  return f;
}
inline int __float_as_int(float f) {
  int i;
  std::memcpy(&i, &f, 4);
  return i;
}
inline double __ddiv_rn(double a, double b) {
  volatile double r = a / b;
  return r;
}
inline double __dsub_rn(double a, double b) {
  volatile double r = a - b;
  return r;
}
inline double __dadd_rn(double a, double b) {
  volatile double r = a + b;
  return r;
}
inline double __dmul_rn(double a, double b) {
  volatile double r = a * b;
  return r;
}
using std::isfinite;
using std::sqrt;
template <class T>
inline T min(T a, T b) {
  return b < a ? b : a;
}
template <class T>
inline T max(T a, T b) {
  return a < b ? b : a;
}

inline unsigned atomicAdd(unsigned* p, unsigned v) {
  return __atomic_fetch_add(p, v, __ATOMIC_SEQ_CST);
}
inline unsigned atomicMin(unsigned* p, unsigned v) {
  unsigned old = __atomic_load_n(p, __ATOMIC_SEQ_CST);
  while (v < old &&
         !__atomic_compare_exchange_n(p, &old, v, false, __ATOMIC_SEQ_CST, __ATOMIC_SEQ_CST)) {
  }
  return old;
}
inline unsigned atomicMax(unsigned* p, unsigned v) {
  unsigned old = __atomic_load_n(p, __ATOMIC_SEQ_CST);
  while (v > old &&
         !__atomic_compare_exchange_n(p, &old, v, false, __ATOMIC_SEQ_CST, __ATOMIC_SEQ_CST)) {
  }
  return old;
}
inline unsigned long long atomicMin(unsigned long long* p, unsigned long long v) {
  unsigned long long old = __atomic_load_n(p, __ATOMIC_SEQ_CST);
  while (v < old &&
         !__atomic_compare_exchange_n(p, &old, v, false, __ATOMIC_SEQ_CST, __ATOMIC_SEQ_CST)) {
  }
  return old;
}

// Kernels without barriers: threads of a block run one after another.
template <class K, class... A>
void emu_launch(K kernel, unsigned grid, unsigned block, A... args) {
  gridDim = dim3(grid);
  blockDim = dim3(block);
  for (unsigned b = 0; b < grid; ++b) {
    for (unsigned t = 0; t < block; ++t) {
      blockIdx = make_uint3(b, 0, 0);
      threadIdx = make_uint3(t, 0, 0);
      kernel(args...);
    }
  }
}

#include <ucontext.h>
#include <functional>
// Kernels with __syncthreads: one fiber per CUDA thread, run round-robin; __syncthreads swaps
// back to the scheduler, so each round advances every thread to its next barrier.
struct EmuFibers {
  ucontext_t scheduler;
  std::vector<ucontext_t> ctx;
  std::vector<std::vector<char>> stacks;
  std::vector<char> done;
  int current = -1;
  std::function<void()> body;
};
inline EmuFibers emu_fibers;
inline void emu_fiber_entry(int t) {
  threadIdx = make_uint3(t, 0, 0);
  emu_fibers.body();
  emu_fibers.done[t] = 1;
  swapcontext(&emu_fibers.ctx[t], &emu_fibers.scheduler);
}
inline void __syncthreads() {
  const int t = emu_fibers.current;
  swapcontext(&emu_fibers.ctx[t], &emu_fibers.scheduler);
  threadIdx = make_uint3(t, 0, 0);
}
template <class K, class... A>
void emu_launch_sync(K kernel, unsigned grid, unsigned block, A... args) {
  gridDim = dim3(grid);
  blockDim = dim3(block);
  EmuFibers& f = emu_fibers;
  f.ctx.resize(block);
  f.stacks.resize(block);
  f.done.assign(block, 0);
  for (auto& s : f.stacks) s.resize(256 * 1024);
  f.body = [&] {
    kernel(args...);
  };
  for (unsigned b = 0; b < grid; ++b) {
    blockIdx = make_uint3(b, 0, 0);
    std::fill(f.done.begin(), f.done.end(), 0);
    for (unsigned t = 0; t < block; ++t) {
      getcontext(&f.ctx[t]);
      f.ctx[t].uc_stack.ss_sp = f.stacks[t].data();
      f.ctx[t].uc_stack.ss_size = f.stacks[t].size();
      f.ctx[t].uc_link = nullptr;
      makecontext(&f.ctx[t], reinterpret_cast<void (*)()>(emu_fiber_entry), 1, int(t));
    }
    for (;;) {
      unsigned finished = 0, running = 0;
      for (unsigned t = 0; t < block; ++t) {
        if (f.done[t]) {
          ++finished;
          continue;
        }
        ++running;
        f.current = int(t);
        swapcontext(&f.scheduler, &f.ctx[t]);
      }
      if (running == 0) break;
      if (finished != 0) {
        std::fprintf(stderr, "emu: divergent barrier\n");
        std::abort();
      }
    }
  }
}

template <class T>
inline cudaError_t cudaFuncGetAttributes(cudaFuncAttributes*, T*) {
  return cudaSuccess;
}

namespace cub {
struct DeviceScan {
  template <class In, class Out, class N>
  static cudaError_t ExclusiveSum(void* temp, std::size_t& bytes, In in, Out out, N n,
                                  cudaStream_t = nullptr) {
    if (temp == nullptr) {
      bytes = 1;
      return cudaSuccess;
    }
    unsigned long long acc = 0;
    for (N i = 0; i < n; ++i) {
      const auto v = in[i];
      out[i] = static_cast<unsigned>(acc);
      acc += v;
    }
    return cudaSuccess;
  }
};
}  // namespace cub
