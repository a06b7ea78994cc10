// Tests of learn/json_log: one parseable object per line, appended across reopenings (a resumed
// run, DESIGN.md section 7).
#include "learn/common/json_log.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "geometry/core/error.h"

namespace arapd::learn {
namespace {

namespace fs = std::filesystem;

class JsonLogFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("arapd_json_log_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::vector<std::string> lines(const fs::path& path) const {
    std::ifstream in(path);
    std::vector<std::string> result;
    for (std::string line; std::getline(in, line);) result.push_back(line);
    return result;
  }

  fs::path dir_;
};

TEST_F(JsonLogFile, TwoWritesGiveTwoParseableLines) {
  const fs::path path = dir_ / "log.jsonl";
  JsonLog log(path.string());
  log.write({{"stage", "autoencoder"}, {"epoch", 1}, {"loss", 0.5}});
  // Visible before the log is closed: every line is flushed.
  ASSERT_EQ(lines(path).size(), 1u);
  log.write({{"stage", "autoencoder"}, {"epoch", 2}, {"loss", 0.25}});
  const std::vector<std::string> read = lines(path);
  ASSERT_EQ(read.size(), 2u);
  const nlohmann::json first = nlohmann::json::parse(read[0]);
  const nlohmann::json second = nlohmann::json::parse(read[1]);
  EXPECT_EQ(first.at("epoch"), 1);
  EXPECT_EQ(second.at("loss"), 0.25);
  EXPECT_EQ(second.at("stage"), "autoencoder");
}

TEST_F(JsonLogFile, ReopeningAppends) {
  const fs::path path = dir_ / "log.jsonl";
  { JsonLog(path.string()).write({{"epoch", 1}}); }
  { JsonLog(path.string()).write({{"epoch", 2}}); }
  const std::vector<std::string> read = lines(path);
  ASSERT_EQ(read.size(), 2u);
  EXPECT_EQ(nlohmann::json::parse(read[0]).at("epoch"), 1);
  EXPECT_EQ(nlohmann::json::parse(read[1]).at("epoch"), 2);
}

TEST_F(JsonLogFile, LineCutShortByAKilledRunIsEndedBeforeAppending) {
  const fs::path path = dir_ / "log.jsonl";
  {
    std::ofstream out(path);
    out << "{\"epoch\": 1}\n{\"epo";  // killed mid-write
  }
  JsonLog(path.string()).write({{"epoch", 2}});
  const std::vector<std::string> read = lines(path);
  ASSERT_EQ(read.size(), 3u);
  EXPECT_EQ(read[1], "{\"epo");
  EXPECT_EQ(nlohmann::json::parse(read[2]).at("epoch"), 2);
}

TEST_F(JsonLogFile, NonFiniteDoublesAreWrittenAsNull) {
  const fs::path path = dir_ / "log.jsonl";
  JsonLog log(path.string());
  log.write({{"loss", std::nan("")}, {"grad", INFINITY}});
  const nlohmann::json record = nlohmann::json::parse(lines(path).at(0));
  EXPECT_TRUE(record.at("loss").is_null());
  EXPECT_TRUE(record.at("grad").is_null());
}

TEST_F(JsonLogFile, InvalidUtf8IsReplacedNotThrown) {
  const fs::path path = dir_ / "log.jsonl";
  JsonLog log(path.string());
  log.write({{"name", std::string("bad\xff")}});
  EXPECT_NO_THROW(nlohmann::json::parse(lines(path).at(0)));
}

TEST_F(JsonLogFile, RecordMustBeAnObject) {
  JsonLog log((dir_ / "log.jsonl").string());
  EXPECT_THROW(log.write(nlohmann::json::array({1, 2})), std::invalid_argument);
  EXPECT_TRUE(lines(dir_ / "log.jsonl").empty());
}

TEST_F(JsonLogFile, UnopenablePathNamesIt) {
  const std::string path = (dir_ / "no_such_dir" / "log.jsonl").string();
  try {
    JsonLog log(path);
    FAIL() << "no error for " << path;
  } catch (const geometry::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(JsonLog(dir_.string()), geometry::InputError);  // a directory
}

}  // namespace
}  // namespace arapd::learn
