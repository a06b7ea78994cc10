#pragma once
// The partial views of conditional generation (paper section "Conditional Generation": the
// condition is a partial point cloud): simulated single-view scans of a collection's meshes
// (geometry/collection/point_collection.h sample_partial_view: the front-facing side from a
// direction uniform on the sphere, area-uniform samples, Gaussian noise), [conditional]'s
// view_points points each. A view is a function of the run's seed, the shape's index in the
// collection, the view's number and its stream, so training can rebuild its views on resume
// and the test views (arapd-complete --reconstruct-test, arapd-eval --conditional) are never
// among the training views. No LibTorch in this header.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/core/types.h"
#include "learn/common/config.h"

namespace arapd::learn {

enum class ViewStream : std::uint64_t {
  kTraining = 0,  // the views a conditional model trains on (conditional.views per shape)
  kTest = 1,      // the held-out views of the evaluation and of --reconstruct-test
};

struct PartialView {
  geometry::MatrixX3d points;  // view_points by 3, the data's units
  Eigen::Vector3d direction;   // unit vector from the shape towards the viewpoint
};

// View `view` of collection shape `shape_index` (vertices V, the template's faces F).
PartialView make_partial_view(const geometry::MatrixX3d& V, const geometry::MatrixX3i& F,
                              std::int64_t shape_index, int view, const ConditionalConfig& config,
                              std::uint64_t run_seed, ViewStream stream);

}  // namespace arapd::learn
