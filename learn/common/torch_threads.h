#pragma once
// The thread counts of a run's numerical libraries (LibTorch, OpenBLAS, Eigen).

namespace arapd::learn {

// Sets LibTorch's intra-op threads, and OpenBLAS's and Eigen's to match: `threads` > 0 as given,
// else the hardware thread count (LibTorch here starts at 1). Returns the count set. On this
// project's 2-core machine the small networks of the demo config train faster on one thread
// (docs/benchmarks.md), which is why configs/demo.toml and tiny.toml say threads = 1.
int set_torch_threads(int threads);

}  // namespace arapd::learn
