#include "bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "gpu/backend.h"

namespace arapd::bench {

Bench::Bench(bool quick, gpu::Backend& backend, std::vector<std::string> only, int cost_matrix)
    : quick_(quick),
      cost_matrix_(cost_matrix),
      backend_(backend),
      backend_name_(backend.name()),
      only_(std::move(only)) {}

double Bench::time(const std::function<void()>& fn, int repeats) const {
  using clock = std::chrono::steady_clock;
  if (quick_) repeats = std::min(repeats, 3);
  fn();  // warm-up: page faults, caches, thread pool start
  std::vector<double> t;
  double total = 0;
  while (static_cast<int>(t.size()) < repeats || (total < 0.2 && t.size() < 1000)) {
    const auto t0 = clock::now();
    fn();
    const double s = std::chrono::duration<double>(clock::now() - t0).count();
    t.push_back(s);
    total += s;
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

void Bench::add(const std::string& kernel, const std::string& size, double median_s, double work,
                const std::string& unit, double max_abs_err, const std::string& note) {
  Row r{kernel, backend_name_, size, median_s, median_s > 0 ? work / median_s : 0.0,
        unit,   max_abs_err,   note};
  std::printf("%-22s %-7s %-34s %12.6g s %12.4g %-14s err %.3g%s%s\n", r.kernel.c_str(),
              r.backend.c_str(), r.size.c_str(), r.median_s, r.throughput, r.unit.c_str(),
              r.max_abs_err, r.note.empty() ? "" : "  # ", r.note.c_str());
  std::fflush(stdout);
  rows_.push_back(std::move(r));
}

bool Bench::selected(const std::string& family) const {
  return only_.empty() || std::find(only_.begin(), only_.end(), family) != only_.end();
}

std::vector<Registration>& registry() {
  static std::vector<Registration> r;
  return r;
}

bool register_bench(const char* family, BenchFn fn) {
  registry().push_back({family, fn});
  return true;
}

}  // namespace arapd::bench
