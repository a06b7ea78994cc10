#include "geometry/mesh/sample_surface.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/core/error.h"

namespace arapd::geometry {

PointSet sample_surface(const TriMesh& mesh, Index num_samples,
                        const SampleSurfaceOptions& options) {
  const MatrixX3d& V = mesh.V;
  const MatrixX3i& F = mesh.F;
  if (num_samples < 0) {
    throw InputError("sample_surface: num_samples is " + std::to_string(num_samples) +
                     " (expected >= 0)");
  }
  if (F.rows() == 0) throw InputError("sample_surface: mesh has no triangles");
  if (!V.allFinite()) throw InputError("sample_surface: mesh.V has a non-finite coordinate");
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (F(f, c) < 0 || F(f, c) >= V.rows()) {
        throw InputError("sample_surface: mesh.F(" + std::to_string(f) + ", " + std::to_string(c) +
                         ") = " + std::to_string(F(f, c)) + " is outside [0, " +
                         std::to_string(V.rows()) + ")");
      }
    }
  }

  // Unnormalized face normals (length = 2 area) and the cumulative area distribution.
  MatrixX3d face_n(F.rows(), 3);
  std::vector<double> cumulative(std::size_t(F.rows()));
  double total = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    face_n.row(f) = (b - a).cross(c - a);
    total += 0.5 * face_n.row(f).norm();
    cumulative[std::size_t(f)] = total;
  }
  if (!(total > 0)) throw InputError("sample_surface: mesh has zero total area");

  MatrixX3d vertex_n;
  if (options.normals == SampleNormals::kInterpolatedVertex) {
    vertex_n = MatrixX3d::Zero(V.rows(), 3);
    for (Eigen::Index f = 0; f < F.rows(); ++f) {
      for (int c = 0; c < 3; ++c) vertex_n.row(F(f, c)) += face_n.row(f);
    }
  }

  PointSet out;
  out.P.resize(num_samples, 3);
  out.N.resize(num_samples, 3);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (Index s = 0; s < num_samples; ++s) {
    // Triangle f with probability area_f / total; upper_bound skips zero-area triangles (their
    // cumulative value equals the previous one).
    const double u = uniform(rng) * total;
    const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), u);
    const Eigen::Index f = std::min<Eigen::Index>(it - cumulative.begin(), F.rows() - 1);
    const double r1 = std::sqrt(uniform(rng)), r2 = uniform(rng);
    const double wa = 1.0 - r1, wb = r1 * (1.0 - r2), wc = r1 * r2;
    out.P.row(s) = wa * V.row(F(f, 0)) + wb * V.row(F(f, 1)) + wc * V.row(F(f, 2));
    const Eigen::RowVector3d nf = face_n.row(f).normalized();
    if (options.normals == SampleNormals::kFace) {
      out.N.row(s) = nf;
    } else {
      const Eigen::RowVector3d n =
          wa * vertex_n.row(F(f, 0)) + wb * vertex_n.row(F(f, 1)) + wc * vertex_n.row(F(f, 2));
      const double len = n.norm();
      out.N.row(s) = len > 0 ? Eigen::RowVector3d(n / len) : nf;
    }
  }
  return out;
}

}  // namespace arapd::geometry
