#pragma once
// Meshing a code of the implicit path (issue 18; paper section 4: "for implicit generators, we
// convert an implicit surface into a triangular mesh for evaluation"): the decoder g(x, z) is
// sampled coarse to fine over a box (geometry/kernels/coarse_to_fine_grid.h: only cells that
// can hold the zero level set are refined), marching cubes runs on the selected kernel backend
// (cpu, vulkan, cuda), and the mesh's topology is reported (components, genus of each).

#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "geometry/core/types.h"
#include "geometry/kernels/coarse_to_fine_grid.h"
#include "gpu/backend.h"
#include "learn/implicit/implicit_decoder.h"

namespace arapd::learn {

struct ImplicitMeshOptions {
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(-1.0);  // the box, data units
  Eigen::RowVector3d hi = Eigen::RowVector3d::Constant(1.0);
  // 17 coarse samples and 3 halvings: an effective 129^3 grid.
  geometry::CoarseToFineOptions grid = [] {
    geometry::CoarseToFineOptions g;
    g.coarse = 17;
    g.levels = 3;
    return g;
  }();
  // CPU decoders: evaluate with the fused forward (implicit_decoder_kernels.h; agrees with
  // LibTorch's to ~1e-6 relative) rather than LibTorch's layers.
  bool fused = true;
  // Threads of the fused forward; 0 = every hardware thread. Meshing is inference: the run's
  // training thread count (run.threads, often 1) does not apply.
  int threads = 0;
  // Components of the marching-cubes mesh whose area is below this fraction of the largest
  // one's are removed (geometry/mesh/drop_small_components.h): the few-cell "floaters" a
  // learned function leaves where it crosses zero away from the surface. 0 keeps everything.
  double min_component_fraction = 0.0;
};

struct ImplicitMesh {
  geometry::TriMesh mesh;          // welded, oriented (marching_cubes.h); empty if no crossing
  bool empty = true;               // the decoder's values never cross zero in the box
  int components = 0;              // connected components of the mesh
  bool closed = false;             // every component a closed oriented 2-manifold
  std::vector<int> genus;          // per component (-1 where not closed)
  int dropped_components = 0;      // removed by min_component_fraction (not in `components`)
  double dropped_area = 0;         // their total area, squared data units
  std::int64_t evaluations = 0;    // decoder evaluations spent
  std::int64_t dense_samples = 0;  // what the dense grid would have cost
  double grid_seconds = 0, marching_seconds = 0;
  // One closed component of genus 0: a plausible body surface (issue 18's target).
  bool is_sphere_like() const { return components == 1 && closed && genus[0] == 0; }
};

// The surface {g(x, z) = 0} of one code z (d) under `decoder` (evaluated under NoGrad, in
// batches of options.grid.batch points, on the decoder's device).
ImplicitMesh mesh_implicit(ImplicitDecoder& decoder, const torch::Tensor& z, gpu::Backend& backend,
                           const ImplicitMeshOptions& options = {});

}  // namespace arapd::learn
