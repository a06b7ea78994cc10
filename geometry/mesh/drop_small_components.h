#pragma once
// Removing the small connected components of a mesh: the "floaters" that marching cubes of a
// learned implicit function leaves where the network crosses zero away from the surface.

#include "geometry/core/types.h"

namespace arapd::geometry {

struct DroppedComponents {
  TriMesh mesh;             // the kept components, vertices renumbered in their original order
  Index kept = 0;           // components kept
  Index dropped = 0;        // components removed
  double dropped_area = 0;  // their total area, squared units of V
};

// Keeps the components (by shared vertices, connected_components.h) whose area is at least
// min_fraction times the area of the largest one; vertices no kept triangle references are
// removed. min_fraction = 0 keeps everything; 1 keeps the largest component (and any of equal
// area). A mesh without triangles comes back as it is. Throws InputError when an index of F is
// outside [0, #V) or min_fraction is outside [0, 1].
DroppedComponents drop_small_components(const TriMesh& mesh, double min_fraction);

}  // namespace arapd::geometry
