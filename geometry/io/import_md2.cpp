#include "geometry/io/import_md2.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <numeric>
#include <vector>

#if ARAPD_WITH_ASSIMP
#include <assimp/config.h>
#include <assimp/mesh.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#endif

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/mesh/enclosed_volume.h"

namespace arapd::geometry {
namespace {

constexpr std::size_t kHeaderBytes = 68;  // 17 int32
constexpr std::size_t kFrameNameOffset = 24;
constexpr std::size_t kFrameNameBytes = 16;

struct Md2Header {
  std::int32_t num_frames = 0;
  std::int32_t frame_size = 0;
  std::int32_t offset_frames = 0;
  std::vector<std::string> frame_names;
};

std::int32_t read_int32(const std::vector<char>& bytes, std::size_t offset) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes[offset + i]);
  return static_cast<std::int32_t>(v);
}

Md2Header read_md2_header(const std::string& path) {
  detail::require_nonempty_file("import_md2", path);
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  if (bytes.size() < kHeaderBytes) {
    throw InputError("import_md2: '" + path + "' is truncated (" + std::to_string(bytes.size()) +
                     " bytes, an MD2 header has " + std::to_string(kHeaderBytes) + ")");
  }
  if (std::memcmp(bytes.data(), "IDP2", 4) != 0) {
    throw InputError("import_md2: '" + path + "' is not an MD2 file (magic is not \"IDP2\")");
  }
  Md2Header h;
  h.frame_size = read_int32(bytes, 16);
  h.num_frames = read_int32(bytes, 40);
  h.offset_frames = read_int32(bytes, 56);
  if (h.num_frames <= 0) {
    throw InputError("import_md2: '" + path + "' has " + std::to_string(h.num_frames) +
                     " frames, expected at least one");
  }
  const auto end = static_cast<std::int64_t>(h.offset_frames) +
                   static_cast<std::int64_t>(h.num_frames) * h.frame_size;
  if (h.offset_frames < 0 || h.frame_size < 40 || end > static_cast<std::int64_t>(bytes.size())) {
    throw InputError("import_md2: '" + path + "' is truncated: " + std::to_string(h.num_frames) +
                     " frames of " + std::to_string(h.frame_size) + " bytes from byte " +
                     std::to_string(h.offset_frames) + " need " + std::to_string(end) +
                     " bytes, the file has " + std::to_string(bytes.size()));
  }
  for (std::int32_t k = 0; k < h.num_frames; ++k) {
    const char* name = bytes.data() + h.offset_frames + static_cast<std::size_t>(k) * h.frame_size +
                       kFrameNameOffset;
    h.frame_names.emplace_back(name, strnlen(name, kFrameNameBytes));
  }
  return h;
}

#if ARAPD_WITH_ASSIMP
// Key of one coordinate for welding: the bit pattern of the float (with -0 as +0), or the
// index of its tolerance cell.
std::int64_t weld_key(float x, double tolerance) {
  if (tolerance > 0) return static_cast<std::int64_t>(std::floor(x / tolerance));
  if (x == 0.0f) x = 0.0f;
  std::int32_t bits = 0;
  std::memcpy(&bits, &x, sizeof bits);
  return bits;
}

using Edge = std::pair<Index, Index>;

Edge edge_key(Index a, Index b) {
  return {std::min(a, b), std::max(a, b)};
}

// Removes faces until no edge has more than two faces, one face at a time (order in
// ImportMd2Options::remove_non_manifold_faces). Returns the number of faces removed.
std::int64_t remove_non_manifold_faces(std::vector<Index>& faces) {
  std::int64_t removed = 0;
  while (true) {
    const std::size_t num_faces = faces.size() / 3;
    std::map<Edge, int> count;
    for (std::size_t f = 0; f < num_faces; ++f) {
      for (int k = 0; k < 3; ++k) ++count[edge_key(faces[3 * f + k], faces[3 * f + (k + 1) % 3])];
    }
    std::int64_t best = -1;
    std::pair<int, int> best_score{0, 0};
    for (std::size_t f = 0; f < num_faces; ++f) {
      std::pair<int, int> score{0, 0};
      for (int k = 0; k < 3; ++k) {
        const int c = count[edge_key(faces[3 * f + k], faces[3 * f + (k + 1) % 3])];
        score.first += c > 2;
        score.second += c == 1;
      }
      if (score.first > 0 && score >= best_score) {
        best = static_cast<std::int64_t>(f);
        best_score = score;
      }
    }
    if (best < 0) return removed;
    faces.erase(faces.begin() + 3 * best, faces.begin() + 3 * best + 3);
    ++removed;
  }
}
#endif  // ARAPD_WITH_ASSIMP

}  // namespace

bool import_md2_available() {
#if ARAPD_WITH_ASSIMP
  return true;
#else
  return false;
#endif
}

ShapeCollection import_md2(const std::string& path, const ImportOptions& options,
                           const ImportMd2Options& md2_options) {
  const Md2Header header = read_md2_header(path);
#if !ARAPD_WITH_ASSIMP
  // The header checks above need no assimp, so bad files get the same errors in every build.
  (void)options;
  (void)md2_options;
  throw InputError(path + ": MD2 import needs assimp, and this build has none " +
                   "(ARAPD_WITH_ASSIMP=OFF, " + std::to_string(header.num_frames) +
                   " frames not read)");
#else
  const std::int64_t S = header.num_frames;

  // corners[s] holds frame s's corner positions, 3 per triangle.
  std::vector<std::vector<float> > corners(static_cast<std::size_t>(S));
  std::int64_t num_triangles = -1;
  Assimp::Importer importer;
  for (std::int64_t s = 0; s < S; ++s) {
    importer.SetPropertyInteger(AI_CONFIG_IMPORT_MD2_KEYFRAME, static_cast<int>(s));
    const aiScene* scene = importer.ReadFile(path, 0);
    const std::string where = "import_md2: '" + path + "' frame " + std::to_string(s);
    if (scene == nullptr) throw InputError(where + ": assimp: " + importer.GetErrorString());
    if (scene->mNumMeshes != 1) {
      throw InputError(where + ": assimp returned " + std::to_string(scene->mNumMeshes) +
                       " meshes, expected 1");
    }
    const aiMesh* mesh = scene->mMeshes[0];
    if (num_triangles < 0) num_triangles = mesh->mNumFaces;
    if (mesh->mNumFaces != num_triangles || mesh->mNumVertices != 3 * mesh->mNumFaces) {
      throw InputError(where + ": assimp returned " + std::to_string(mesh->mNumFaces) +
                       " faces and " + std::to_string(mesh->mNumVertices) + " corners, expected " +
                       std::to_string(num_triangles) + " unwelded triangles as in frame 0");
    }
    std::vector<float>& frame = corners[s];
    frame.resize(3 * static_cast<std::size_t>(mesh->mNumVertices));
    for (unsigned t = 0; t < mesh->mNumFaces; ++t) {
      const aiFace& face = mesh->mFaces[t];
      if (face.mNumIndices != 3) {
        throw InputError(where + ": face " + std::to_string(t) + " has " +
                         std::to_string(face.mNumIndices) + " corners, expected 3");
      }
      for (unsigned k = 0; k < 3; ++k) {
        // Address corners by (triangle, corner) so the order is the same in every frame even
        // if assimp's vertex numbering changed.
        const aiVector3D& p = mesh->mVertices[face.mIndices[k]];
        const std::size_t c = 3 * t + k;
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
          throw InputError(where + ": triangle " + std::to_string(t) +
                           " has a non-finite coordinate");
        }
        frame[3 * c + 0] = p.x;
        frame[3 * c + 1] = p.y;
        frame[3 * c + 2] = p.z;
      }
    }
  }
  if (num_triangles <= 0) throw InputError("import_md2: '" + path + "' has no triangles");

  // Weld: corners whose position tuples over all frames agree become one vertex, numbered in
  // order of their first corner.
  const std::size_t C = 3 * static_cast<std::size_t>(num_triangles);
  std::vector<std::int64_t> keys(C * 3 * static_cast<std::size_t>(S));
  const std::size_t stride = 3 * static_cast<std::size_t>(S);
  for (std::size_t c = 0; c < C; ++c) {
    for (std::int64_t s = 0; s < S; ++s) {
      for (int k = 0; k < 3; ++k) {
        keys[c * stride + 3 * s + k] = weld_key(corners[s][3 * c + k], md2_options.weld_tolerance);
      }
    }
  }
  std::vector<std::size_t> order(C);
  std::iota(order.begin(), order.end(), 0);
  auto key_less = [&](std::size_t a, std::size_t b) {
    return std::lexicographical_compare(keys.begin() + a * stride, keys.begin() + (a + 1) * stride,
                                        keys.begin() + b * stride, keys.begin() + (b + 1) * stride);
  };
  std::stable_sort(order.begin(), order.end(), key_less);
  std::vector<std::size_t> group_leader(C);  // smallest corner index of each corner's group
  for (std::size_t i = 0; i < C;) {
    std::size_t j = i + 1;
    while (j < C && !key_less(order[i], order[j])) ++j;
    // stable_sort keeps equal keys in corner order, so order[i] is the group's first corner.
    for (std::size_t k = i; k < j; ++k) group_leader[order[k]] = order[i];
    i = j;
  }
  std::vector<Index> vertex_of(C, -1);
  std::vector<std::size_t> first_corner;
  for (std::size_t c = 0; c < C; ++c) {
    const std::size_t leader = group_leader[c];
    if (vertex_of[leader] < 0) {
      vertex_of[leader] = static_cast<Index>(first_corner.size());
      first_corner.push_back(leader);
    }
    vertex_of[c] = vertex_of[leader];
  }
  const auto n = static_cast<std::int64_t>(first_corner.size());

  ShapeCollection c;
  c.manifest.kind = CollectionKind::kMesh;
  std::vector<Index> faces;
  std::int64_t dropped = 0;
  for (std::int64_t t = 0; t < num_triangles; ++t) {
    const Index a = vertex_of[3 * t], b = vertex_of[3 * t + 1], d = vertex_of[3 * t + 2];
    if (a == b || b == d || a == d) {
      ++dropped;
      continue;
    }
    faces.insert(faces.end(), {a, b, d});
  }
  const std::int64_t non_manifold =
      md2_options.remove_non_manifold_faces ? remove_non_manifold_faces(faces) : 0;
  c.shapes = ShapeStack(S, n);
  for (std::int64_t s = 0; s < S; ++s) {
    auto shape = c.shapes.shape(s);
    for (std::int64_t v = 0; v < n; ++v) {
      for (int k = 0; k < 3; ++k) shape(v, k) = corners[s][3 * first_corner[v] + k];
    }
  }
  TriMesh& t = c.template_mesh;
  t.V = c.shapes.shape(0).cast<double>();
  t.F = Eigen::Map<const MatrixX3i>(faces.data(), static_cast<Eigen::Index>(faces.size() / 3), 3);
  bool flipped = false;
  if (md2_options.orient_outward && t.F.rows() > 0 && enclosed_volume(t.V, t.F) < 0) {
    t.F.col(1).swap(t.F.col(2));
    flipped = true;
  }
  c.manifest.shape_names = header.frame_names;
  c.manifest.attributes["md2_frames"] = std::to_string(S);
  c.manifest.attributes["md2_triangles"] = std::to_string(num_triangles);
  c.manifest.attributes["md2_corners"] = std::to_string(C);
  c.manifest.attributes["md2_dropped_faces"] = std::to_string(dropped);
  c.manifest.attributes["md2_removed_non_manifold_faces"] = std::to_string(non_manifold);
  c.manifest.attributes["md2_flipped"] = flipped ? "true" : "false";
  detail::finish_import(c, options, detail::default_collection_name(path),
                        "MD2 model '" + path + "' (" + std::to_string(S) +
                            " frames imported through assimp, corners welded across all frames)");
  return c;
#endif  // ARAPD_WITH_ASSIMP
}

}  // namespace arapd::geometry
