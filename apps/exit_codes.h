#pragma once
// The exit-code convention of every program (DESIGN.md section 6): 0 success, 2 bad input
// (geometry::InputError: the message names the file, field or option), 1 any other failure.
// Messages go to stderr behind the program's name.

#include <exception>
#include <iostream>
#include <string>

#include "geometry/core/error.h"

namespace arapd::apps {

// Runs body() (returning the exit code of a success path) and maps exceptions to exit codes.
template <class Body>
int run_with_exit_codes(const std::string& prefix, Body&& body) {
  try {
    return body();
  } catch (const geometry::InputError& e) {
    std::cerr << prefix << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << prefix << e.what() << "\n";
    return 1;
  }
}

}  // namespace arapd::apps
