#include "geometry/io/read_mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/ply_header.h"
#include "geometry/mesh/openmesh_convert.h"

namespace arapd::geometry {
namespace {

struct DeclaredCounts {
  long vertices = -1;
  long faces = -1;
  bool from_header = true;  // false for OBJ: counted from its "v" and "f" lines
};

// Element counts an OFF or PLY header declares, to detect truncated files and faces OpenMesh
// drops without a word (a face repeating a vertex index). OBJ's come from check_obj_faces.
std::optional<DeclaredCounts> declared_counts(const std::string& path, const std::string& ext) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  DeclaredCounts c;
  if (ext == ".off") {
    // "OFF" (possibly with prefixes like "NOFF", or "OFF V F E" on one line), then V F E.
    std::string word;
    if (!(in >> word) || word.find("OFF") == std::string::npos) return std::nullopt;
    std::getline(in, line);
    std::istringstream rest(line);
    if (rest >> c.vertices >> c.faces) return c;
    while (std::getline(in, line)) {
      const auto first = line.find_first_not_of(" \t\r");
      if (first == std::string::npos || line[first] == '#') continue;
      std::istringstream counts(line);
      if (counts >> c.vertices >> c.faces) return c;
      return std::nullopt;
    }
    return std::nullopt;
  }
  if (ext == ".ply") {
    while (std::getline(in, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      std::istringstream words(line);
      std::string kw, element;
      long n = -1;
      words >> kw;
      if (kw == "end_header") return c;
      if (kw == "element" && (words >> element >> n)) {
        if (element == "vertex") c.vertices = n;
        if (element == "face") c.faces = n;
      }
    }
    return std::nullopt;
  }
  return std::nullopt;
}

// A header may claim more elements than the file can hold (a truncated download, a hostile
// file): OpenMesh reserves memory for the declared counts first, so billions of vertices end in
// std::bad_alloc without naming the file. Every vertex takes at least 3 bytes (three 1-byte
// binary coordinates; ASCII needs 6) and every face at least 4 (a 1-byte count and three 1-byte
// indices; ASCII needs 8), so the file size bounds the counts before anything is allocated.
void reject_implausible_counts(const std::string& path, const DeclaredCounts& declared) {
  constexpr std::uintmax_t kMinVertexBytes = 3;
  constexpr std::uintmax_t kMinFaceBytes = 4;
  const std::uintmax_t bytes = std::filesystem::file_size(path);
  const std::uintmax_t vertices = declared.vertices > 0 ? declared.vertices : 0;
  const std::uintmax_t faces = declared.faces > 0 ? declared.faces : 0;
  // The first two comparisons keep the sum below from overflowing.
  if (vertices > bytes / kMinVertexBytes || faces > bytes / kMinFaceBytes ||
      vertices * kMinVertexBytes + faces * kMinFaceBytes > bytes) {
    throw InputError("read_mesh: '" + path + "' declares " + std::to_string(declared.vertices) +
                     " vertices and " + std::to_string(std::max(declared.faces, 0L)) +
                     " faces, more than its " + std::to_string(bytes) +
                     " bytes can hold (at least 3 bytes a vertex and 4 a face); truncated or "
                     "corrupt header?");
  }
}

// Every OBJ face line before OpenMesh sees it: at least three corners, each starting with a
// vertex index (1-based, or negative counting back) of a vertex defined above. OpenMesh asserts
// on a corner without a vertex index ("f /2 3", found by the read_mesh fuzzer) and drops faces
// with bad indices. Returns the counts of "v" and "f" lines (a polygon becomes at least one
// triangle), which read_mesh compares with what OpenMesh read.
DeclaredCounts check_obj_faces(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  long vertices = 0, faces = 0;
  for (long lineno = 1; std::getline(in, line); ++lineno) {
    if (line.size() < 2 || (line[1] != ' ' && line[1] != '\t')) continue;
    if (line[0] == 'v') ++vertices;
    if (line[0] != 'f') continue;
    ++faces;
    std::istringstream words(line.substr(2));
    int corners = 0;
    for (std::string corner; words >> corner; ++corners) {
      char* end = nullptr;
      const long index = std::strtol(corner.c_str(), &end, 10);
      const long resolved = index < 0 ? vertices + index + 1 : index;
      if (end == corner.c_str() || (*end != '\0' && *end != '/') || resolved < 1 ||
          resolved > vertices)
        throw InputError("read_mesh: '" + path + "' line " + std::to_string(lineno) +
                         ": face corner '" + corner + "' does not name one of the " +
                         std::to_string(vertices) + " vertices defined above it");
    }
    if (corners < 3)
      throw InputError("read_mesh: '" + path + "' line " + std::to_string(lineno) + ": a face of " +
                       std::to_string(corners) + " corners, expected at least 3");
  }
  return {vertices, faces, /*from_header=*/false};
}

// OpenMesh's ASCII readers stop at a "nan" or "inf" token and then report the faces that use the
// missing vertices, which hides the cause; find such tokens first and name their line.
void reject_non_finite_tokens(const std::string& path, const std::string& ext) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  bool in_ply_header = ext == ".ply";
  for (long lineno = 1; std::getline(in, line); ++lineno) {
    if (in_ply_header) {
      if (line.rfind("format binary", 0) == 0) return;  // binary PLY: checked after reading
      if (line.rfind("end_header", 0) == 0) in_ply_header = false;
      continue;
    }
    if (!line.empty() && line[0] == '#') continue;
    std::istringstream words(line);
    std::string word;
    while (words >> word) {
      char* end = nullptr;
      const double v = std::strtod(word.c_str(), &end);
      if (end != word.c_str() && *end == '\0' && !std::isfinite(v)) {
        throw InputError("read_mesh: '" + path + "' line " + std::to_string(lineno) + ": '" + word +
                         "' is not a finite coordinate");
      }
    }
  }
}

}  // namespace

TriMesh read_mesh(const std::string& path) {
  const std::string ext = detail::lower_extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    throw InputError("read_mesh: '" + path + "' has extension '" + ext +
                     "', expected .obj, .ply or .off");
  }
  detail::require_nonempty_file("read_mesh", path);
  // PLY goes to OpenMesh through a stream of its checked bytes (geometry/io/ply_header.h).
  std::istringstream ply;
  if (ext == ".ply") ply.str(detail::checked_ply_bytes("read_mesh", path));
  // One pass over an OBJ checks its faces and counts its elements.
  const std::optional<DeclaredCounts> declared =
      ext == ".obj" ? std::optional<DeclaredCounts>(check_obj_faces(path))
                    : declared_counts(path, ext);
  if (declared && declared->from_header) reject_implausible_counts(path, *declared);
  reject_non_finite_tokens(path, ext);
  detail::OmMesh om;
  OpenMesh::IO::Options opt;
  std::string errors;
  bool ok = false;
  {
    detail::OpenMeshErrorCapture capture;
    ok = ext == ".ply" ? OpenMesh::IO::read_mesh(om, ply, ".ply", opt)
                       : OpenMesh::IO::read_mesh(om, path, opt);
    errors = capture.text();
  }
  if (!ok) {
    throw InputError("read_mesh: '" + path + "' could not be parsed as " + ext.substr(1) +
                     (errors.empty() ? std::string() : ": " + errors));
  }
  if (om.n_vertices() == 0) throw InputError("read_mesh: '" + path + "' has no vertices");
  long split = 0;
  for (const auto fh : om.faces()) split += om.status(fh).fixed_nonmanifold();
  if (split > 0 || errors.find("complex") != std::string::npos) {
    throw InputError("read_mesh: '" + path + "' has " + std::to_string(split) +
                     " faces on non-manifold edges or vertices (OpenMesh would have to duplicate "
                     "their vertices); expected an edge-manifold triangle mesh");
  }
  if (!errors.empty()) {
    // The importer drops faces with invalid or repeated indices and reports it here.
    throw InputError("read_mesh: '" + path +
                     "' has faces that could not be read (a face repeating a vertex index, or an "
                     "index out of range): " +
                     errors);
  }
  if (declared) {
    if (declared->vertices >= 0 && declared->vertices != static_cast<long>(om.n_vertices())) {
      throw InputError("read_mesh: '" + path + "' " +
                       (declared->from_header ? "declares " : "has ") +
                       std::to_string(declared->vertices) + " vertices but " +
                       std::to_string(om.n_vertices()) + " were read (truncated file?)");
    }
    if (declared->faces >= 0 && static_cast<long>(om.n_faces()) < declared->faces) {
      throw InputError(
          "read_mesh: '" + path + "' " + (declared->from_header ? "declares " : "has ") +
          std::to_string(declared->faces) + " faces but " + std::to_string(om.n_faces()) +
          " could be read: a face repeating a vertex index, or a truncated file; "
          "expected triangles of three distinct vertices");
    }
  }
  TriMesh mesh;
  mesh.V.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  for (const auto vh : om.vertices()) {
    const auto& pt = om.point(vh);
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(pt[k])) {
        throw InputError("read_mesh: '" + path + "' vertex " + std::to_string(vh.idx()) +
                         " has a non-finite coordinate");
      }
      mesh.V(vh.idx(), k) = pt[k];
    }
  }
  mesh.F.resize(static_cast<Eigen::Index>(om.n_faces()), 3);
  for (const auto fh : om.faces()) {
    int c = 0;
    for (const auto vh : om.fv_range(fh)) mesh.F(fh.idx(), c++) = vh.idx();
  }
  return mesh;
}

}  // namespace arapd::geometry
