#pragma once
// r_deform (paper section "Stage III", eq. Eq:Deformation:i and the p_c-th percentile) with the
// rotation fits and the percentile run by a kernel backend: what Stage III scoring and
// arapd-eval call, so `--gpu-backend` reaches them. Same arguments, result and errors as
// geometry::r_deform (geometry/kernels/r_deform.h), which is its CPU reference.

#include <vector>

#include "geometry/kernels/r_deform.h"
#include "gpu/backend.h"

namespace arapd::gpu {

std::vector<float> r_deform(Backend& backend, const geometry::ShapeStackView& shapes,
                            const geometry::ShapeStackView& reference,
                            const std::vector<std::vector<geometry::Index>>& closest,
                            const geometry::Adjacency& adjacency,
                            const geometry::RDeformOptions& options = {});

}  // namespace arapd::gpu
