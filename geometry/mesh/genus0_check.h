#pragma once
// Is a triangle mesh a single closed genus-0 surface (a topological sphere)? Stage III of the
// paper ("Implicit generative model") sets the weight w(z) of a synthetic shape to zero unless
// its extracted surface is a single genus-0 component (V - E + F = 2); this is that test, with
// the reason when it fails.

#include <string>

#include "geometry/core/types.h"

namespace arapd::geometry {

// Why a mesh is not a single closed genus-0 surface: the first failed condition, in this order.
enum class Genus0Failure {
  kNone,                      // it is one
  kEmpty,                     // no triangles
  kDegenerateFace,            // a triangle repeats a vertex index
  kNonManifoldEdge,           // an edge in three or more triangles
  kBoundary,                  // an edge in only one triangle (the surface is open)
  kMisorientedEdge,           // two triangles run an edge the same way (inconsistent orientation)
  kNonManifoldVertex,         // the triangles around a vertex form several fans (a pinch)
  kMultipleComponents,        // more than one connected component (by shared vertices)
  kWrongEulerCharacteristic,  // one closed oriented manifold, but chi != 2 (genus > 0)
};

struct Genus0Check {
  bool ok = false;                                // a single closed genus-0 oriented 2-manifold
  Genus0Failure failure = Genus0Failure::kEmpty;  // kNone exactly when ok
  std::string reason;                             // human-readable failure with counts; empty if ok
  Index num_components = 0;                       // connected components by shared vertices
  Index euler_characteristic = 0;                 // V - E + F over the whole mesh (referenced V)
  Index genus = -1;  // genus when the mesh is one closed oriented manifold, else -1

  explicit operator bool() const { return ok; }
};

// Checks the triangles F (#F by 3 indices; only referenced vertices count, so isolated rows of
// the vertex matrix are ignored). Throws InputError on a negative index.
Genus0Check genus0_check(const MatrixX3i& F);

}  // namespace arapd::geometry
