#pragma once
// The binary part of a report: vertex positions, triangles and per-vertex scalars as
// little-endian typed arrays, base64-encoded into data.js (a classic script, since Chromium
// blocks fetch() and module scripts from file://). Shapes of one collection share their
// triangles, so identical face arrays are stored once.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/core/types.h"

namespace arapd::apps::report {

// RFC 4648 base64 (with padding) of size bytes.
std::string base64(const void* data, std::size_t size);

// Buffers referenced by index from the report's JSON: {"type": "f32" | "u32", "data": base64}.
class Payload {
 public:
  // #V by 3 positions (any units) as one float32 buffer; returns its index.
  int add_vertices(const geometry::MatrixX3d& V);
  // #F by 3 triangle indices as a uint32 buffer, shared with an identical earlier array.
  int add_faces(const geometry::MatrixX3i& F);
  // One float32 per vertex (e.g. a reconstruction error in the report's units).
  int add_scalars(const std::vector<float>& values);

  // Total bytes before base64.
  std::size_t bytes() const { return bytes_; }
  // The "buffers" array of the report's JSON.
  const nlohmann::json& buffers() const { return buffers_; }

 private:
  int add(const char* type, const void* data, std::size_t size);

  nlohmann::json buffers_ = nlohmann::json::array();
  std::vector<std::pair<geometry::MatrixX3i, int>> faces_;
  std::size_t bytes_ = 0;
};

}  // namespace arapd::apps::report
