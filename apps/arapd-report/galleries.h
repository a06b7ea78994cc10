#pragma once
// Galleries of the report from arapd-sample's output folders (docs/training.md, "Sample"):
// random shapes next to their nearest training shape (what d_n measures), an interpolation strip
// between two training shapes, reconstructions coloured by per-vertex error.

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/arapd-report/inputs.h"
#include "apps/arapd-report/payload.h"

namespace arapd::apps::report {

struct GalleryOptions {
  int max_items = 200;  // shapes read per folder (the first ones by file name); 0: all
};

// One gallery from an arapd-sample folder, mode from its summary.json:
// {"id", "kind": "random" | "interpolate" | "reconstruct", "title", "folder", "summary",
//  "cells": [{"label", "views": [{"label", "role", "vertices", "faces", "error"?}]}],
//  "colorbar": {"max", "unit"} (reconstruct)}. Views of one cell are shown side by side with one
// camera; "vertices", "faces" and "error" are indices into payload's buffers; lengths (labels,
// error) are in data's report unit (millimetres for metres). data may be null: then no nearest
// training shapes nor interpolation ends. Throws InputError naming the folder when it is not an
// arapd-sample folder or a file in it does not read.
nlohmann::json read_sample_gallery(const std::filesystem::path& folder, const Dataset* data,
                                   Payload& payload, const GalleryOptions& options,
                                   std::vector<std::string>& notes);

// Folds every "reconstruct" gallery into the first one (one colour scale for all of them).
void merge_reconstructions(nlohmann::json& galleries);

}  // namespace arapd::apps::report
