#pragma once
// The exit-code convention of every program (DESIGN.md section 6): 0 success, 2 bad input
// (geometry::InputError: the message names the file, field or option), 1 any other failure
// (geometry::OutputError for a file that could not be written: it names the file and the
// reason). Messages go to stderr behind the program's name.

#include <exception>
#include <filesystem>
#include <iostream>
#include <string>

#include "geometry/core/error.h"
#include "geometry/core/simd_level.h"

namespace arapd::apps {

// Runs body() (returning the exit code of a success path) and maps exceptions to exit codes.
// "cannot create directories '/out/x': Read-only file system" for libstdc++'s "filesystem
// error: cannot create directories: Read-only file system [/out/x]".
inline std::string describe(const std::filesystem::filesystem_error& e) {
  std::string operation = e.what();
  const std::string head = "filesystem error: ";
  if (operation.rfind(head, 0) == 0) operation.erase(0, head.size());
  const std::size_t reason = operation.find(": " + e.code().message());
  if (reason != std::string::npos) operation.erase(reason);
  std::string text = operation;
  if (!e.path1().empty()) text += " '" + e.path1().string() + "'";
  if (!e.path2().empty()) text += " to '" + e.path2().string() + "'";
  return text + ": " + e.code().message();
}

template <class Body>
int run_with_exit_codes(const std::string& prefix, Body&& body) {
  try {
    geometry::best_simd_level();  // a bad ARAPD_ISA is refused here, before any work
    return body();
  } catch (const geometry::InputError& e) {
    std::cerr << prefix << e.what() << "\n";
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {
    std::cerr << prefix << describe(e) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << prefix << e.what() << "\n";
    return 1;
  }
}

}  // namespace arapd::apps
