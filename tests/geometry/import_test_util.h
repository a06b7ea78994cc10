#pragma once
// Shared fixture of the importer tests: a fresh temporary folder per test and an expectation
// that an InputError names the file.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "geometry/error.h"

namespace arapd::geometry::testing {

class TempFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) /
           ("arapd_import_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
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
