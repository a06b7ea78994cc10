#pragma once
// Area-weighted random sampling of points (with normals) on a triangle mesh surface: the
// surface and off-surface samples of the implicit decoder's loss (DESIGN.md section 2, Stage I)
// and point clouds made from meshes (section 4).

#include <cstdint>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Which normal each sample carries.
enum class SampleNormals {
  kFace,                // the unit normal of the sampled triangle (piecewise constant)
  kInterpolatedVertex,  // barycentric blend of area-weighted vertex normals, renormalized
};

struct SampleSurfaceOptions {
  // Seed of the std::mt19937_64 that draws the samples; same seed, mesh and count give the same
  // samples on every platform with the same standard library.
  std::uint64_t seed = 0;
  // Normals written to PointSet::N.
  SampleNormals normals = SampleNormals::kFace;
};

// num_samples points drawn independently and uniformly with respect to surface area: a triangle
// is picked with probability area / total area, then a point uniformly inside it by the
// square-root parameterisation of Osada et al. 2002, p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b
// + sqrt(r1) r2 c. mesh.V is #V by 3 (units kept), mesh.F is #F by 3 counter-clockwise from
// outside, so normals point outward (types.h). Vertex normals for kInterpolatedVertex are the
// sums of the unnormalized normals (2 area x unit normal) of the incident triangles.
// Returns P (num_samples by 3, same units as V) and N (num_samples by 3, unit length; a sample
// whose interpolated normal vanishes gets its face normal). Zero-area triangles are never picked.
// Throws InputError when num_samples < 0, F is empty, an index is out of range, V has a
// non-finite coordinate or the total area is zero.
PointSet sample_surface(const TriMesh& mesh, Index num_samples,
                        const SampleSurfaceOptions& options = {});

}  // namespace arapd::geometry
