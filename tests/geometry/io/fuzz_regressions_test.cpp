// Replays every input kept under tests/data/fuzz/TARGET (findings of scripts/fuzz.sh, once
// fixed, and hand-made seeds) through the same target functions the libFuzzer harnesses run
// (fuzz/geometry_targets.h): each must be refused with an InputError or read, never crash,
// throw another kind or break what the reader promises (a trap). Under scripts/test.sh
// --sanitize this also checks them with ASan and UBSan.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "fuzz/geometry_targets.h"

namespace arapd::fuzz {
namespace {

// tests/data/fuzz, from tests/geometry/io/fuzz_regressions_test.cpp.
const fs::path kFuzzData =
    fs::path(__FILE__).parent_path().parent_path().parent_path() / "data" / "fuzz";

std::vector<std::uint8_t> bytes_of(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs every kept input of `target` through `run`; returns how many there were.
int replay(const std::string& target, int (*run)(const std::uint8_t*, std::size_t)) {
  const fs::path dir = kFuzzData / target;
  int count = 0;
  if (!fs::is_directory(dir)) return 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::vector<std::uint8_t> input = bytes_of(entry.path());
    EXPECT_NO_THROW(run(input.data(), input.size())) << entry.path();
    ++count;
  }
  return count;
}

TEST(FuzzRegressions, KeptInputsAreRefusedOrReadCleanly) {
  EXPECT_TRUE(fs::is_directory(kFuzzData)) << kFuzzData;
  int total = 0;
  total += replay("read_mesh", read_mesh);
  total += replay("read_point_set", read_point_set);
  total += replay("npy", npy);
  total += replay("bvh", bvh);
  total += replay("md2", md2);
  total += replay("collection_json", collection_json);
  EXPECT_GT(total, 0);
}

}  // namespace
}  // namespace arapd::fuzz
