#pragma once
// A skinned body surface around any skeleton: the template mesh of the built-in `human` and
// `animal` families (DESIGN.md section 4), standing in for SMPL/SMAL's template and weights.
//
// Construction: a smooth implicit union of tapered capsules, one per bone, plus optional
// ellipsoids (Bloomenthal & Wyvill's implicit skeletons; smooth minimum as in Quilez,
// "smooth minimum", quadratic polynomial form), sampled on a grid and meshed with our marching
// cubes, the largest component kept, decimated with OpenMesh's quadric decimater
// (geometry/mesh/decimate.h) to the target vertex count.
//
// Conventions:
// - A bone is a joint j with a parent p: the segment from the rest position of p to the rest
//   position of j (rest positions: sums of offsets along the chain, skeleton.h). The root has no
//   bone, so a skeleton needs at least one non-root joint or one ellipsoid.
// - Bone -> joint mapping of the skinning weights: forward kinematics rotates joint p's frame
//   about p and carries its children's offsets, so the bone p -> j moves rigidly with joint p.
//   The weight of bone p -> j is given to joint p (its LBS transform G_p(pose) G_p(rest)^-1).
//   Bones that share a parent add their weights on that joint. Leaf joints (BVH end sites) get no
//   weight from bones. An ellipsoid's weight goes to the joint it is attached to.
// - Skinning weights: raw weights per shape from its distance (BodySurfaceOptions::
//   weight_falloff), smoothed on the mesh, summed per joint; the 4 largest joints are kept (ties:
//   lower joint index), weights below 1e-4 of their sum dropped, the rest renormalised to sum 1.
// - The mesh is in the skeleton's units, in the rest pose, counter-clockwise seen from outside.
// - Deterministic: the same inputs give the same mesh and weights, for any thread count.

#include <vector>

#include <Eigen/Core>

#include "geometry/body/linear_blend_skinning.h"
#include "geometry/body/skeleton.h"
#include "geometry/core/types.h"

namespace arapd::geometry {

// Radii of the tapered capsule around one bone, in the skeleton's units. A capsule is the union
// of the balls centred on the segment with radius interpolated linearly between the ends.
struct BoneShape {
  double radius_start = 0;  // at the parent's end (rest position of p), >= 0
  double radius_end = 0;    // at the joint's end (rest position of j), >= 0
};

// An axis-aligned (in the rest pose, in the skeleton's frame) ellipsoid carried by one joint,
// e.g. a head or a chest.
struct BodyEllipsoid {
  Index joint = 0;                                      // joint that carries (and skins) it
  Eigen::Vector3d center = Eigen::Vector3d::Zero();     // offset from the joint's rest position
  Eigen::Vector3d semi_axes = Eigen::Vector3d::Ones();  // half extents along x, y, z, > 0
};

struct BodySurfaceOptions {
  // One entry per joint: bones[j] shapes the bone parent(j) -> j (bones[root] is ignored). A bone
  // whose two radii are 0 adds no volume and no skinning influence. Empty: every bone gets both
  // radii 0.12 * its length, at least 0.02 * the largest extent of the rest skeleton.
  std::vector<BoneShape> bones;
  // Extra volumes, each skinned to its joint.
  std::vector<BodyEllipsoid> ellipsoids;
  // Smooth-minimum blend radius k (skeleton units): shapes closer than k are joined by a fillet;
  // where two surfaces meet at equal distance the union bulges by k / 4. 0: half the smallest
  // positive radius (of bones and ellipsoid semi-axes).
  double blend_radius = 0;
  // Grid samples along the longest axis of the bounding box of all shapes. 0: chosen so the
  // spacing is at most a third of the smallest positive radius and marching cubes gives about
  // four times target_vertices (capped at 640).
  Index grid_resolution = 0;
  // Vertices of the decimated mesh (the result has exactly this many). About 1500 for the
  // built-in families; 6890 for SMPL-scale runs.
  Index target_vertices = 1500;
  // Raw skinning weights are w_b = exp(-((d_b - d_min) / sigma_b)^2), with d_b the distance of a
  // vertex to the surface of shape b (0 inside), d_min the smallest of them, and sigma_b this
  // factor times the mean radius of shape b (ellipsoid: mean semi-axis): the blend zone around a
  // joint scales with the local thickness. Dimensionless, > 0.
  double weight_falloff = 0.25;
  // Iterations of weight smoothing w <- w + lambda * (mean of the 1-ring - w), i.e. the graph
  // Laplacian L of geometry/mesh/graph_laplacian.h scaled by the inverse degree. They run on the
  // marching-cubes mesh before decimation (edges about one grid cell), and the decimated mesh
  // takes the rows of its vertices (a subset): the smoothing reaches as far on a coarse target as
  // on a fine one.
  int smoothing_iterations = 20;
  // Step lambda of each smoothing iteration, in (0, 1].
  double smoothing_step = 0.5;
};

struct BodySurface {
  TriMesh mesh;             // closed genus-0 edge-manifold surface, rest pose, skeleton units
  SkinningWeights weights;  // per vertex: up to 4 joints, weights >= 0 summing to 1
};

// Builds the body surface of `skeleton` (joints parents first) shaped by `options`.
// Throws InputError when the skeleton is malformed (a parent not before its child, a
// non-finite offset), options.bones has neither 0 nor num_joints entries, a radius or
// semi-axis is negative or non-finite, an ellipsoid names a missing joint, there is no shape
// with volume, target_vertices < 4, or the meshed union is not one closed genus-0 surface (the
// message gives the reason; usually radii too thin for the grid or shapes that do not touch).
BodySurface body_surface(const Skeleton& skeleton, const BodySurfaceOptions& options = {});

}  // namespace arapd::geometry
