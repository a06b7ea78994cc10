// Whole-or-nothing writes (geometry/core/file_util.h) and the run-folder lock
// (geometry/core/file_lock.h). A full disk is simulated with RLIMIT_FSIZE in a forked child, so
// the test needs neither root nor a small file system: past the limit write(2) fails with EFBIG,
// as it fails with ENOSPC on a full disk, through the same code path.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "geometry/core/error.h"
#include "geometry/core/file_lock.h"
#include "geometry/core/file_util.h"
#include "geometry/io/npy.h"
#include "geometry/io/write_mesh.h"
#include "geometry/mesh/icosphere.h"

namespace arapd::geometry {
namespace {
namespace fs = std::filesystem;

class FileUtil : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("arapd_file_util_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Names in dir_ (the temporaries are hidden files, so they count).
  int count_files() const {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }

  std::string read(const fs::path& p) const {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }

  // Runs body() in a child whose files may not grow past `limit` bytes; returns what the child
  // reports: 0 when body() threw OutputError whose message holds `expect`, 1 when it returned,
  // 2 when it threw something else, 3 when the message was wrong.
  template <class Body>
  int in_child_with_file_limit(rlim_t limit, const std::string& expect, Body&& body) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      std::signal(SIGXFSZ, SIG_IGN);  // write(2) then fails with EFBIG instead of a signal
      const rlimit r{limit, limit};
      ::setrlimit(RLIMIT_FSIZE, &r);
      int code = 1;
      try {
        body();
      } catch (const OutputError& e) {
        code = std::string(e.what()).find(expect) != std::string::npos ? 0 : 3;
      } catch (...) {
        code = 2;
      }
      ::_exit(code);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 100 + WTERMSIG(status);
  }

  fs::path dir_;
};

TEST_F(FileUtil, WritesBytesWholeAndReplacesAnOldFile) {
  const fs::path target = dir_ / "a.bin";
  write_file_atomically(target.string(), std::string("old contents"));
  const std::string bytes("\0\1\2 new", 7);
  write_file_atomically(target.string(), bytes);
  EXPECT_EQ(read(target), bytes);
  EXPECT_EQ(count_files(), 1);  // no temporary left beside it
}

TEST_F(FileUtil, StreamWriterThatThrowsWritesNothing) {
  const fs::path target = dir_ / "b.txt";
  EXPECT_THROW(write_file_atomically(target.string(),
                                     [](std::ostream& out) {
                                       out << "half";
                                       throw InputError("the writer gave up");
                                     }),
               InputError);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_EQ(count_files(), 0);
}

TEST_F(FileUtil, MissingFolderIsAnOutputErrorNamingFileAndReason) {
  const std::string target = (dir_ / "no" / "such" / "c.txt").string();
  try {
    write_file_atomically(target, std::string("x"));
    FAIL() << "expected OutputError";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find(target), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos)
        << e.what();
  }
}

// The old behaviour this replaces: a full disk left a truncated file and reported success.
TEST_F(FileUtil, FullDiskFailsCleanlyAndKeepsThePreviousFile) {
  const fs::path target = dir_ / "d.bin";
  write_file_atomically(target.string(), std::string("previous"));
  const std::string big(64 * 1024, 'x');
  EXPECT_EQ(in_child_with_file_limit(4096, "File too large",
                                     [&] { write_file_atomically(target.string(), big); }),
            0);
  EXPECT_EQ(read(target), "previous");
  EXPECT_EQ(count_files(), 1);
}

TEST_F(FileUtil, FullDiskFailsEveryMeshAndArrayWriter) {
  const TriMesh mesh = icosphere(3);  // 92 vertices, 180 faces: past 1 KiB in every format
  for (const std::string name : {"m.ply", "m.obj", "m.off"}) {
    for (const bool binary : {false, true}) {
      EXPECT_EQ(in_child_with_file_limit(1024, "File too large",
                                         [&] {
                                           write_mesh((dir_ / name).string(), mesh, {binary});
                                         }),
                0)
          << name << (binary ? " binary" : " ascii");
    }
  }
  const std::vector<float> values(4096, 1.0f);
  EXPECT_EQ(in_child_with_file_limit(
                1024, "File too large",
                [&] {
                  write_npy((dir_ / "a.npy").string(),
                            make_npy_array<float>({4096}, values.data()));
                }),
            0);
  EXPECT_EQ(count_files(), 0);
}

TEST_F(FileUtil, ReadFileBytesNamesAMissingFile) {
  const std::string missing = (dir_ / "missing.txt").string();
  try {
    read_file_bytes(missing);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
}

TEST_F(FileUtil, LockRefusesASecondHolderNamingThePid) {
  const std::string path = (dir_ / ".lock").string();
  EXPECT_EQ(FileLock::holder(path), -1);  // no file yet
  {
    const FileLock first(path, "run folder 'x'");
    EXPECT_EQ(FileLock::holder(path), ::getpid());
    // flock locks belong to open file descriptions, so a second open in this process conflicts
    // exactly as another process would.
    try {
      const FileLock second(path, "run folder 'x'");
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("run folder 'x' is in use by process " + std::to_string(::getpid())),
                std::string::npos)
          << what;
    }
  }
  EXPECT_EQ(FileLock::holder(path), -1);  // released with its object
  const FileLock again(path, "run folder 'x'");
}

TEST_F(FileUtil, LockOnAFolderLocksTheFolderItself) {
  const FileLock first(dir_.string(), "folder", FileLock::Wait::kYes);
  EXPECT_THROW(FileLock(dir_.string(), "folder"), InputError);
  EXPECT_EQ(count_files(), 0);  // nothing created inside
}

TEST_F(FileUtil, LockIsReleasedWhenItsHolderIsKilled) {
  const std::string path = (dir_ / ".lock").string();
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const FileLock held(path, "run");
    const char c = 'x';
    [[maybe_unused]] const ssize_t n = ::write(ready[1], &c, 1);
    ::pause();
    ::_exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  EXPECT_EQ(FileLock::holder(path), pid);
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  EXPECT_EQ(FileLock::holder(path), -1);
  const FileLock mine(path, "run");
  ::close(ready[0]);
  ::close(ready[1]);
}

}  // namespace
}  // namespace arapd::geometry
