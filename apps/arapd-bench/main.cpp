// arapd-bench: times every geometry kernel over a sweep of sizes on the chosen backends,
// validates each result against the double-precision CPU reference, prints a table and writes
// JSON rows {kernel, backend, size, median_s, throughput, unit, max_abs_err} (DESIGN.md section 6).
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "bench.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/core/simd_level.h"
#include "gpu/backend.h"
#include "gpu/make_backend.h"

namespace {

// Kernel families whose bench goes through gpu::Backend and so runs on every backend.
const std::set<std::string> kBackendFamilies = {"distances", "marching_cubes", "percentile",
                                                "rotations"};

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// Writes the JSON to a temporary name then renames it, so a crash leaves no partial file.
void write_json_atomically(const std::string& path, const nlohmann::json& j) {
  arapd::geometry::write_file_atomically(path, j.dump(1) + "\n");
}

// With more than one backend: for every (kernel, size) timed on the cpu backend and another one,
// the other's median time over the cpu's (above 1: slower than the cpu backend).
void print_ratio_table(const nlohmann::json& rows) {
  std::map<std::pair<std::string, std::string>, double> cpu;
  for (const auto& r : rows) {
    if (r["backend"] == "cpu") cpu[{r["kernel"], r["size"]}] = r["median_s"].get<double>();
  }
  bool header = false;
  for (const auto& r : rows) {
    if (r["backend"] == "cpu") continue;
    const auto it = cpu.find({r["kernel"], r["size"]});
    if (it == cpu.end() || it->second <= 0) continue;
    if (!header) {
      std::printf("\n# time ratio to the cpu backend (same run)\n%-22s %-7s %-34s %10s\n", "kernel",
                  "backend", "size", "ratio");
      header = true;
    }
    std::printf("%-22s %-7s %-34s %9.2fx\n", r["kernel"].get<std::string>().c_str(),
                r["backend"].get<std::string>().c_str(), r["size"].get<std::string>().c_str(),
                r["median_s"].get<double>() / it->second);
  }
}

}  // namespace

// --validate: the largest max_abs_err a row may report, per kernel, against the double-precision
// reference each family computes (see the row notes for what the error is measured on). The
// kernels run in float32 on inputs of unit scale, so 1e-5 leaves two orders of magnitude over
// what every backend shows today (1e-7 .. 3e-9); the percentile selects an element and exact OT
// solves a linear program, so both must agree exactly (OT up to the rounding of its cost sum).
namespace {

const std::map<std::string, double> kTolerances = {
    {"chamfer+hausdorff", 1e-5},
    {"chamfer_costmatrix", 1e-5},
    {"marching_cubes", 1e-5},
    {"marching_cubes_batch", 1e-5},
    {"exact_ot", 1e-9},
    {"percentile", 0.0},
    {"rotation_fit_3x3", 1e-5},
    {"rotation_fit_mesh", 1e-5},
    // mesh_ae: the fused kernel against the reference (gradients relative to their largest
    // entry; decoded vertices in metres), float32 sums in another order.
    {"mesh_ae_train", 1e-4},
    {"mesh_ae_decode", 1e-5},
};

// Prints one line per row over its tolerance (or without one) and a summary; returns the count.
int validate_rows(const nlohmann::json& rows) {
  int failures = 0;
  for (const auto& row : rows) {
    const std::string kernel = row["kernel"];
    const auto tolerance = kTolerances.find(kernel);
    const double err = row["max_abs_err"];
    if (tolerance == kTolerances.end() || !(err <= tolerance->second)) {
      ++failures;
      std::printf("# validate: FAIL %s %s %s: max_abs_err %.3g, tolerance %s\n", kernel.c_str(),
                  row["backend"].get<std::string>().c_str(), row["size"].get<std::string>().c_str(),
                  err,
                  tolerance == kTolerances.end() ? "none defined"
                                                 : std::to_string(tolerance->second).c_str());
    }
  }
  if (failures == 0)
    std::printf("# validate: %zu rows within tolerance\n", rows.size());
  else
    std::printf("# validate: %d of %zu rows over tolerance\n", failures, rows.size());
  return failures;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "arapd-bench: time the geometry kernels over a sweep of sizes, validated against the "
      "double-precision CPU reference.\nEach row: kernel, backend, size, median seconds per call, "
      "throughput, max abs error vs reference."};
  std::string backends = "cpu";
  bool quick = false;
  std::string json_path;
  std::string only;
  int threads = 0;
  app.add_option("--gpu-backend", backends,
                 "comma-separated backends to time: cpu, vulkan, cuda, auto (a backend that "
                 "cannot start ends the run with exit code 2, naming what is missing). Kernel "
                 "families not yet on a backend are skipped for it with a note")
      ->capture_default_str();
  app.add_flag("--quick", quick, "small sizes only (under a minute on 2 cores)");
  app.add_option("--json", json_path, "write the rows as JSON to FILE");
  app.add_option("--only", only,
                 "comma-separated kernel families to run (default: all); see --list");
  bool list = false;
  app.add_flag("--list", list, "list the kernel families and exit");
  app.add_option("--threads", threads, "OpenMP threads (default: all hardware threads)");
  int cost_matrix = 0;
  app.add_option("--cost-matrix", cost_matrix,
                 "distances: also time one S x S squared-Chamfer cost matrix of S shapes of 2048 "
                 "points, one collection against itself, in a single untimed-warm-up call (the "
                 "paper's d_W protocol: 2000)")
      ->check(CLI::NonNegativeNumber);
  bool validate = false;
  app.add_flag("--validate", validate,
               "check every row's max_abs_err against the kernel's documented tolerance "
               "(kTolerances in main.cpp); exit 1 naming the rows that exceed it");
  CLI11_PARSE(app, argc, argv);

  auto& reg = arapd::bench::registry();
  std::sort(reg.begin(), reg.end(),
            [](const auto& a, const auto& b) { return a.family < b.family; });
  if (list) {
    for (const auto& r : reg) std::cout << r.family << "\n";
    return 0;
  }
  const std::vector<std::string> only_list = split_commas(only);
  for (const auto& f : only_list) {
    if (std::none_of(reg.begin(), reg.end(), [&](const auto& r) { return r.family == f; })) {
      std::cerr << "arapd-bench: --only: unknown kernel family '" << f << "' (see --list)\n";
      return 2;
    }
  }
  const int nthreads =
      threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  omp_set_num_threads(std::max(1, nthreads));

  // Every figure names the CPU and the SIMD path it was measured on (ARAPD_ISA caps it).
  try {
    std::printf("# cpu: %s\n", arapd::geometry::cpu_and_simd_description().c_str());
  } catch (const arapd::geometry::InputError& e) {
    std::cerr << "arapd-bench: " << e.what() << "\n";
    return 2;
  }
  nlohmann::json rows = nlohmann::json::array();
  for (const std::string& backend : split_commas(backends)) {
    std::unique_ptr<arapd::gpu::Backend> be;
    try {
      be = arapd::gpu::make_backend(arapd::gpu::parse_backend_kind(backend));
    } catch (const std::exception& e) {
      std::cerr << "arapd-bench: --gpu-backend " << backend << ": " << e.what() << "\n";
      return 2;
    }
    arapd::bench::Bench bench(quick, *be, only_list, cost_matrix);
    std::printf("# backend %s (%s), %d threads%s\n", be->name().c_str(), be->device_name().c_str(),
                nthreads, quick ? ", quick" : "");
    std::printf("# %s\n", be->selection_message().c_str());
    std::printf("%-22s %-7s %-34s %14s %12s %-14s %s\n", "kernel", "backend", "size", "median",
                "throughput", "unit", "max_abs_err");
    for (const auto& r : reg) {
      if (!bench.selected(r.family)) continue;
      // Families that call geometry/ directly time the CPU reference only; the others go
      // through the backend (distances, marching_cubes, percentile, rotations).
      if (be->name() != "cpu" && kBackendFamilies.count(r.family) == 0) {
        std::printf("# %s: not on the %s backend yet (issue 6); skipped\n", r.family.c_str(),
                    be->name().c_str());
        continue;
      }
      try {
        r.fn(bench);
      } catch (const std::exception& e) {
        std::cerr << "arapd-bench: family '" << r.family << "' failed: " << e.what() << "\n";
        return 1;
      }
    }
    for (const auto& r : bench.rows()) {
      rows.push_back({{"kernel", r.kernel},
                      {"backend", r.backend},
                      {"size", r.size},
                      {"median_s", r.median_s},
                      {"throughput", r.throughput},
                      {"unit", r.unit},
                      {"max_abs_err", r.max_abs_err},
                      {"note", r.note}});
    }
  }
  print_ratio_table(rows);
  int failures = validate ? validate_rows(rows) : 0;
  if (!json_path.empty()) {
    try {
      write_json_atomically(json_path, rows);
    } catch (const std::exception& e) {
      std::cerr << "arapd-bench: --json " << json_path << ": " << e.what() << "\n";
      return 1;
    }
    std::printf("# wrote %zu rows to %s\n", rows.size(), json_path.c_str());
  }
  return failures > 0 ? 1 : 0;
}
