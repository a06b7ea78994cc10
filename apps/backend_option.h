#pragma once
// The programs' --gpu-backend option (DESIGN.md section 3): the user's text is parsed once, here
// at the edge, into gpu::BackendKind; learn/common/placement.h then decides from that choice
// what runs where. An unknown name is a CLI11 validation error (exit code 2).
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

#include "gpu/backend.h"

namespace arapd::apps {

// Adds --gpu-backend cpu|vulkan|cuda|auto writing `kind`; its current value is the default.
inline CLI::Option* add_backend_option(CLI::App& app, gpu::BackendKind& kind,
                                       const std::string& description) {
  return app
      .add_option_function<std::string>(
          "--gpu-backend",
          [&kind](const std::string& name) {
            try {
              kind = gpu::parse_backend_kind(name);
            } catch (const std::invalid_argument& e) {
              throw CLI::ValidationError("--gpu-backend", e.what());
            }
          },
          description)
      ->type_name("cpu|vulkan|cuda|auto")
      ->default_str(gpu::backend_kind_name(kind));
}

}  // namespace arapd::apps
