#pragma once
// COMA's mesh pooling (Ranjan et al. 2018, section 3.2) in the batch-major layout of the fused
// autoencoder: one hand-written autograd node per down- or up-sampling.

#include <torch/torch.h>

#include "learn/common/tensor_convert.h"

namespace arapd::learn {

// y_b = M x_b for every shape b: x (B, M.cols(), C) float32 CPU -> (B, M.rows(), C);
// differentiable with respect to x (dx_b = M^T dy_b). `pooling` (a MeshHierarchy down or up
// matrix) is owned by the caller for as long as the graph lives. A bad shape, dtype or device
// throws c10::Error naming the tensor and its shape.
torch::Tensor mesh_pool(const torch::Tensor& x, const SparseOperator& pooling);

}  // namespace arapd::learn
