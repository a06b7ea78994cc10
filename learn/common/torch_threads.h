#pragma once
// The thread counts of a run's numerical libraries (LibTorch, OpenBLAS, Eigen).

namespace arapd::learn {

// Sets LibTorch's intra-op threads, and OpenBLAS's and Eigen's to match: `threads` > 0 as given,
// else the hardware thread count (LibTorch here starts at 1). Returns the count set. On this
// project's 2-core machine the small networks of the demo config train faster on one thread
// (docs/benchmarks.md), which is why configs/demo.toml and tiny.toml say threads = 1.
int set_torch_threads(int threads);

// Keeps the memory a training step frees for the next step (called by set_torch_threads, once
// per process): glibc otherwise maps each tensor over 128 KiB afresh and returns it to the
// system when freed, so every step pays a page fault per 4 KiB of its ~50 MB of activations
// (~10 % of the mesh autoencoder's step on the 2-core VMs, docs/benchmarks.md). Allocations
// under 256 MiB come from the heap, and up to 1 GiB of freed heap is kept.
void keep_freed_memory();

}  // namespace arapd::learn
