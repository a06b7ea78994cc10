#pragma once
// PNG renders of a report through a real renderer: the report page itself, loaded by headless
// Chromium (WebGL on SwiftShader where no GPU is), in its render mode (index.html?render=png),
// which draws every gallery item and a contact sheet with three.js, encodes them with
// canvas.toDataURL and lists them in the DOM that --dump-dom prints.

#include <filesystem>
#include <string>

namespace arapd::apps::report {

struct PngOptions {
  std::string chromium;  // the browser program; empty: `chromium`, `chromium-browser` on PATH
  int size = 384;        // pixels of each view's square
  int timeout_s = 300;   // wall-clock limit of the browser run
};

// The browser program: options.chromium when given, else the first of chromium,
// chromium-browser, google-chrome on PATH; empty when none is found.
std::string find_chromium(const std::string& given);

// Renders the complete report folder dir (index.html and data.js written) into dir/png/: one
// <gallery>_<NNN>.png per gallery item, contact_sheet.png, and the training curves. Returns the
// number of files written. Throws std::runtime_error naming the browser and its last messages
// when it is missing, fails, times out or the page reports a rendering error.
int render_pngs(const std::filesystem::path& dir, const PngOptions& options);

}  // namespace arapd::apps::report
