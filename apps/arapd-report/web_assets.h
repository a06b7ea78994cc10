#pragma once
// The report's page templates (web/index.html, report.js, report.css), embedded at build time
// by embed_web_assets.cmake so the program works from any folder.

#include <cstddef>
#include <vector>

namespace arapd::apps::report {

struct WebAsset {
  const char* name;           // file name in the report folder
  const unsigned char* data;  // its bytes
  std::size_t size;
};

const std::vector<WebAsset>& web_assets();

}  // namespace arapd::apps::report
