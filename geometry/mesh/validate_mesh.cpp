#include "geometry/mesh/validate_mesh.h"

#include <cmath>
#include <sstream>

#include <Eigen/Geometry>

#include "geometry/core/error.h"
#include "geometry/mesh/non_manifold_edges.h"

namespace arapd::geometry {
namespace {

const char* kind_name(MeshIssueKind kind, bool plural) {
  switch (kind) {
    case MeshIssueKind::kEmpty:
      return "empty mesh";
    case MeshIssueKind::kNonFiniteCoordinate:
      return plural ? "vertices with NaN/Inf coordinates" : "vertex with NaN/Inf coordinates";
    case MeshIssueKind::kIndexOutOfRange:
      return plural ? "faces with out-of-range indices" : "face with an out-of-range index";
    case MeshIssueKind::kDegenerateFace:
      return plural ? "degenerate faces" : "degenerate face";
    case MeshIssueKind::kNonManifoldEdge:
      return plural ? "non-manifold edges" : "non-manifold edge";
    case MeshIssueKind::kIsolatedVertex:
      return plural ? "isolated vertices" : "isolated vertex";
  }
  return "?";
}

class Reporter {
 public:
  Reporter(MeshReport& report, const ValidateMeshOptions& options)
      : report_(report), options_(options) {}
  void add(MeshIssueKind kind, bool is_error, Index element, const std::string& message) {
    const int k = static_cast<int>(kind);
    report_.is_error[k] = is_error;
    if (report_.counts[k]++ < options_.max_messages_per_kind) {
      report_.issues.push_back(
          {kind, is_error ? Severity::kError : Severity::kWarning, element, message});
    }
  }

 private:
  MeshReport& report_;
  const ValidateMeshOptions& options_;
};

}  // namespace

bool MeshReport::ok() const {
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    if (counts[k] > 0 && is_error[k]) return false;
  }
  return true;
}

std::string MeshReport::summary() const {
  std::ostringstream out;
  bool first_line = true;
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    if (counts[k] == 0) continue;
    const auto kind = static_cast<MeshIssueKind>(k);
    if (!first_line) out << "; ";
    first_line = false;
    out << (is_error[k] ? "error: " : "warning: ") << counts[k] << " "
        << kind_name(kind, counts[k] != 1);
    for (const MeshIssue& issue : issues) {
      if (issue.kind == kind) {
        out << " (first: " << issue.message << ")";
        break;
      }
    }
  }
  return first_line ? "no issues" : out.str();
}

void MeshReport::throw_if_errors(const std::string& context) const {
  if (ok()) return;
  std::ostringstream out;
  out << context << ": invalid mesh: ";
  bool first = true;
  for (int k = 0; k < kNumMeshIssueKinds; ++k) {
    if (counts[k] == 0 || !is_error[k]) continue;
    const auto kind = static_cast<MeshIssueKind>(k);
    out << (first ? "" : "; ") << counts[k] << " " << kind_name(kind, counts[k] != 1);
    first = false;
    for (const MeshIssue& issue : issues) {
      if (issue.kind == kind) {
        out << " (first: " << issue.message << ")";
        break;
      }
    }
  }
  throw InputError(out.str());
}

MeshReport validate_mesh(const TriMesh& mesh, const ValidateMeshOptions& options) {
  MeshReport report;
  Reporter r(report, options);
  const Index n = static_cast<Index>(mesh.V.rows());
  if (n == 0) r.add(MeshIssueKind::kEmpty, true, -1, "no vertices");
  if (mesh.F.rows() == 0)
    r.add(MeshIssueKind::kEmpty, options.empty_faces_is_error, -1, "no faces");

  for (Index i = 0; i < n; ++i) {
    if (!mesh.V.row(i).allFinite()) {
      r.add(MeshIssueKind::kNonFiniteCoordinate, true, i, "vertex " + std::to_string(i));
    }
  }
  bool indices_ok = true;
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Index v = mesh.F(f, c);
      if (v < 0 || v >= n) {
        r.add(MeshIssueKind::kIndexOutOfRange, true, f,
              "face " + std::to_string(f) + " corner " + std::to_string(c) + " is " +
                  std::to_string(v) + ", expected [0, " + std::to_string(n) + ")");
        indices_ok = false;
        break;
      }
    }
  }
  if (!indices_ok) return report;

  // Degenerate faces: repeated indices, or area negligible against the mesh's size.
  double diag2 = 0;
  if (n > 0 && mesh.V.allFinite()) {
    diag2 = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).squaredNorm();
  }
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    const Index a = mesh.F(f, 0), b = mesh.F(f, 1), c = mesh.F(f, 2);
    if (a == b || b == c || a == c) {
      r.add(MeshIssueKind::kDegenerateFace, options.degenerate_face_is_error, f,
            "face " + std::to_string(f) + " repeats a vertex");
      continue;
    }
    const Eigen::Vector3d pa = mesh.V.row(a), pb = mesh.V.row(b), pc = mesh.V.row(c);
    const double area = 0.5 * (pb - pa).cross(pc - pa).norm();
    if (std::isfinite(area) && area <= options.degenerate_area_tolerance * diag2) {
      r.add(MeshIssueKind::kDegenerateFace, options.degenerate_face_is_error, f,
            "face " + std::to_string(f) + " has area " + std::to_string(area));
    }
  }

  const NonManifoldEdges nm = non_manifold_edges(mesh.F);
  for (Eigen::Index e = 0; e < nm.edges.rows(); ++e) {
    if (nm.face_count[e] < 3) continue;  // boundary edges are fine: open surfaces are allowed
    r.add(MeshIssueKind::kNonManifoldEdge, options.non_manifold_edge_is_error,
          static_cast<Index>(e),
          "edge (" + std::to_string(nm.edges(e, 0)) + ", " + std::to_string(nm.edges(e, 1)) +
              ") in " + std::to_string(nm.face_count[e]) + " faces");
  }

  std::vector<bool> used(n, false);
  for (Index f = 0; f < mesh.F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) used[mesh.F(f, c)] = true;
  }
  if (mesh.F.rows() > 0) {
    for (Index i = 0; i < n; ++i) {
      if (!used[i]) {
        r.add(MeshIssueKind::kIsolatedVertex, options.isolated_vertex_is_error, i,
              "vertex " + std::to_string(i));
      }
    }
  }
  return report;
}

}  // namespace arapd::geometry
