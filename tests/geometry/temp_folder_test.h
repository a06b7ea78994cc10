#pragma once
// Shared fixture of the file-handling tests (I/O, .npy, dataset folders, importers): a fresh
// temporary folder per test, small file helpers, and an expectation that an InputError names
// the file.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry::testing {

class TempFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) /
           ("arapd_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // dir_/name; creates the folders above it so writers can write there.
  std::string path(const std::string& name) const {
    std::filesystem::create_directories((dir_ / name).parent_path());
    return (dir_ / name).string();
  }
  void write_text(const std::string& name, const std::string& text) const {
    std::filesystem::create_directories((dir_ / name).parent_path());
    std::ofstream(path(name), std::ios::binary | std::ios::trunc) << text;
  }
  std::string read_text(const std::string& name) const {
    std::ifstream in(path(name), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  // Entries directly in the test's folder (files and folders).
  std::size_t files_in_dir() const {
    return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(dir_),
                                                  std::filesystem::directory_iterator()));
  }

  // f() throws InputError whose message contains fragment1 (and fragment2).
  template <typename F>
  void expect_input_error(F f, const std::string& fragment1, const std::string& fragment2 = "") {
    try {
      f();
      FAIL() << "expected InputError mentioning " << fragment1;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(fragment1), std::string::npos) << what;
      if (!fragment2.empty()) {
        EXPECT_NE(what.find(fragment2), std::string::npos) << what;
      }
    }
  }

  std::filesystem::path dir_;
};

}  // namespace arapd::geometry::testing
