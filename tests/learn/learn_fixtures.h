#pragma once
// Shared data of the learn/ tests: a small built-in human collection (12 shapes of ~300
// vertices), made once per test program and written to a temporary folder, the tiny config and
// the collection's training shapes as a tensor.

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include <nlohmann/json.hpp>

#include <torch/torch.h>

#include "geometry/body/body_family.h"
#include "geometry/collection/shape_collection.h"
#include "learn/common/config.h"
#include "learn/common/tensor_convert.h"

namespace arapd::learn::testing {

// Removes `path` (a folder this test process made under the temp dir) when the process exits.
// ctest runs every test case in a process of its own, so folders named by pid piled up in /tmp
// (hundreds per CI run) before they were removed. Returns path.
inline std::filesystem::path remove_at_exit(const std::filesystem::path& path) {
  static std::vector<std::filesystem::path> paths;  // constructed before the handler registers
  static const bool registered = [] {
    std::atexit([] {
      std::error_code ignored;
      for (const auto& p : paths) std::filesystem::remove_all(p, ignored);
    });
    return true;
  }();
  (void)registered;
  paths.push_back(path);
  return path;
}

// A dataset folder with `count` human shapes of about 300 vertices (seed 3), made on first use.
inline const std::string& small_human_dir() {
  static const std::string dir = [] {
    const std::filesystem::path path =
        remove_at_exit(std::filesystem::path(::testing::TempDir()) /
                       ("arapd_learn_small_human_" + std::to_string(::getpid())));
    std::filesystem::remove_all(path);
    geometry::BodyFamilyOptions options;
    options.count = 12;
    options.vertices = 300;
    options.seed = 3;
    options.test_fraction = 0.25;
    geometry::BodyModel model;
    const geometry::ShapeCollection collection = geometry::make_body_family(options, &model);
    geometry::write_body_family(path.string(), collection, model);
    return path.string();
  }();
  return dir;
}

inline const geometry::ShapeCollection& small_human() {
  static const geometry::ShapeCollection collection =
      geometry::read_shape_collection(small_human_dir());
  return collection;
}

inline std::string source_path(const std::string& relative) {
  return std::string(ARAPD_SOURCE_DIR) + "/" + relative;
}

// configs/tiny.toml.
inline Config tiny_config() {
  return read_config(source_path("configs/tiny.toml"));
}

// The training shapes of small_human() as a (S_train, n, 3) CPU tensor.
inline torch::Tensor training_shapes() {
  const geometry::ShapeCollection& data = small_human();
  return to_tensor(data.shapes, data.split.train, torch::kCPU);
}

// Whether two lists of tensors (e.g. module parameters) are equal element for element.
inline bool same_tensors(const std::vector<torch::Tensor>& p, const std::vector<torch::Tensor>& q) {
  if (p.size() != q.size()) return false;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!torch::equal(p[i], q[i])) return false;
  return true;
}

// RUN/log.jsonl, one object per line.
inline std::vector<nlohmann::json> read_log(const std::filesystem::path& run) {
  std::ifstream in(run / "log.jsonl");
  std::vector<nlohmann::json> rows;
  for (std::string line; std::getline(in, line);) rows.push_back(nlohmann::json::parse(line));
  return rows;
}

// A fresh folder under the test temp dir named after the running test (removed at exit).
inline std::filesystem::path fresh_folder(const std::string& suffix = "") {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path path =
      remove_at_exit(std::filesystem::path(::testing::TempDir()) /
                     ("arapd_learn_" + std::string(info->test_suite_name()) + "_" + info->name() +
                      suffix + "_" + std::to_string(::getpid())));
  std::filesystem::remove_all(path);
  return path;
}

}  // namespace arapd::learn::testing
