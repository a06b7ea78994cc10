#pragma once
// The harness of arapd-bench: timing, result rows, and the registry of kernel benchmarks.
//
// Each kernel family lives in its own bench_<family>.cpp and registers itself with
// ARAPD_REGISTER_BENCH, so adding a family touches no other file.

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace arapd::gpu {
class Backend;
}

namespace arapd::bench {

// One JSON row of the benchmark output (DESIGN.md section 6).
struct Row {
  std::string kernel;      // e.g. "rotation_fit"
  std::string backend;     // "cpu", later "vulkan", "cuda"
  std::string size;        // human-readable problem size, e.g. "6762v x 100 pairs"
  double median_s = 0;     // median wall time of one call, seconds
  double throughput = 0;   // work units per second (work / median_s)
  std::string unit;        // unit of throughput, e.g. "fits/s"
  double max_abs_err = 0;  // largest absolute deviation from the double-precision reference
  std::string note;        // free text (what the error is measured on, peer figures, ...)
};

class Bench {
 public:
  // backend: the kernel backend the rows time (families that go through gpu::Backend use it;
  // the others call geometry/ directly and run for the cpu backend only).
  Bench(bool quick, gpu::Backend& backend, std::vector<std::string> only, int cost_matrix = 0);

  // Small sizes and fewer repeats (the whole --quick run stays under a minute on 2 cores).
  bool quick() const { return quick_; }
  // --cost-matrix S: the distances family also times one S x S Chamfer cost matrix (0: not).
  int cost_matrix() const { return cost_matrix_; }
  const std::string& backend_name() const { return backend_name_; }
  gpu::Backend& backend() const { return backend_; }

  // Runs fn once to warm up, then repeatedly (at least `repeats` times, 3 in quick mode, and at
  // least 0.2 s in total unless one call is slower) and returns the median seconds per call.
  double time(const std::function<void()>& fn, int repeats = 7) const;

  // Records and prints one row; throughput = work / median_s.
  void add(const std::string& kernel, const std::string& size, double median_s, double work,
           const std::string& unit, double max_abs_err, const std::string& note = "");

  const std::vector<Row>& rows() const { return rows_; }
  // True when the family was selected with --only (or --only was not given).
  bool selected(const std::string& family) const;

 private:
  bool quick_;
  int cost_matrix_;
  gpu::Backend& backend_;
  std::string backend_name_;
  std::vector<std::string> only_;
  std::vector<Row> rows_;
};

using BenchFn = void (*)(Bench&);

struct Registration {
  std::string family;
  BenchFn fn;
};

// Families in registration order (per translation unit; main sorts them by name).
std::vector<Registration>& registry();
bool register_bench(const char* family, BenchFn fn);

}  // namespace arapd::bench

#define ARAPD_REGISTER_BENCH(family, fn) \
  static const bool arapd_bench_registered_##fn = ::arapd::bench::register_bench(family, fn)
