#pragma once
// Validation of a triangle mesh before it enters a collection or a kernel (DESIGN.md section 7):
// every problem is reported with its kind, the element it concerns and a message, as an error
// or a warning the caller can query.

#include <array>
#include <string>
#include <vector>

#include "geometry/core/types.h"

namespace arapd::geometry {

enum class MeshIssueKind {
  kEmpty,                // no vertices, or no faces
  kNonFiniteCoordinate,  // a NaN or Inf coordinate (element: vertex)
  kIndexOutOfRange,      // a face index outside [0, #V) (element: face)
  kDegenerateFace,       // a face repeating a vertex, or of (near) zero area (element: face)
  kNonManifoldEdge,      // an edge shared by three or more faces (element: index into edges)
  kIsolatedVertex,       // a vertex no face uses (element: vertex)
};
inline constexpr int kNumMeshIssueKinds = 6;

enum class Severity { kWarning, kError };

struct MeshIssue {
  MeshIssueKind kind;
  Severity severity;
  Index element;  // vertex or face index, as the kind says
  std::string message;
};

struct ValidateMeshOptions {
  // A face counts as degenerate when its area is below this fraction of the squared diagonal of
  // the mesh's bounding box (scale-free, so millimetres and metres behave the same).
  double degenerate_area_tolerance = 1e-14;
  bool degenerate_face_is_error = true;    // repeated indices or zero area
  bool non_manifold_edge_is_error = true;  // the mesh autoencoder and ARAP need manifold rings
  bool isolated_vertex_is_error = false;   // harmless for most kernels; reported as a warning
  bool empty_faces_is_error = true;        // a point set passed as a mesh
  int max_messages_per_kind = 5;           // issues kept per kind (all are counted)
};

struct MeshReport {
  std::vector<MeshIssue> issues;                   // at most max_messages_per_kind per kind
  std::array<Index, kNumMeshIssueKinds> counts{};  // every occurrence, by kind
  std::array<bool, kNumMeshIssueKinds> is_error{};

  Index count(MeshIssueKind kind) const { return counts[static_cast<int>(kind)]; }
  bool has(MeshIssueKind kind) const { return count(kind) > 0; }
  // True when no issue of error severity was found (warnings allowed).
  bool ok() const;
  // One line per kind found: "error: 3 non-manifold edges (first: edge (4, 9) in 3 faces)".
  std::string summary() const;
  // Throws InputError("<context>: <summary of the errors>") unless ok().
  void throw_if_errors(const std::string& context) const;
};

// Checks mesh (V #V by 3, F #F by 3) for the issues above. Never throws on bad data: that is
// what the report is for. Topology checks are skipped when indices are out of range.
MeshReport validate_mesh(const TriMesh& mesh, const ValidateMeshOptions& options = {});

}  // namespace arapd::geometry
