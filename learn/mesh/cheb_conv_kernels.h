#pragma once
// The float kernels under the fused Chebyshev convolution and mesh pooling (cheb_conv.h,
// mesh_pool.h): plain loops over GCC vectors of 8 floats, compiled once per instruction set and
// chosen at run time by geometry's SIMD levels (geometry/kernels/svd3x3.h). No LibTorch here.
//
// Layout: batch-major, x (B, n, C) row-major, one shape after the other. The batch is split in
// contiguous ranges over OpenMP threads; each shape is computed by one thread in a fixed order,
// and the weight gradients are summed shape by shape in batch order, so every result is the same
// bit for bit whatever the thread count.
//
// Chebyshev convolution (Defferrard et al. 2016, eq. 4-5): y = sum_{k<K} T_k(L) x W_k + b with
// T_0 = I, T_1 = L, T_k = 2 L T_{k-1} - T_{k-2}, L symmetric (chebyshev_laplacian). The sparse
// products run on min(C_in, C_out) channels:
//  - C_in <= C_out: X_k = T_k(L) x by the recursion, then y = [X_0 .. X_{K-1}] [W_0; ..; W_{K-1}];
//  - C_in > C_out: U_k = x W_k, then y = sum_k T_k(L) U_k by Clenshaw's recurrence
//    b_k = U_k + 2 L b_{k+1} - b_{k+2}, y = U_0 + L b_1 - b_2.
// Backward (L symmetric, so T_k(L)^T = T_k(L)), with g the output gradient:
//  - G_k = T_k(L) g (C_out channels): dW_k = x^T G_k, dx = sum_k G_k W_k^T; or
//  - X_k recomputed (C_in channels): dW_k = X_k^T g, dx = sum_k T_k(L) (g W_k^T) by Clenshaw;
// whichever runs fewer sparse channels.

#include <cstdint>

#include <Eigen/SparseCore>

#include "geometry/kernels/svd3x3.h"

namespace arapd::learn {

// A compressed-row view of a float sparse matrix (Eigen's row-major storage): row i holds the
// entries outer[i] .. outer[i + 1] - 1, at columns inner[p] with values values[p].
struct CsrView {
  std::int64_t rows = 0;
  std::int64_t cols = 0;
  const int* outer = nullptr;  // rows + 1 offsets
  const int* inner = nullptr;  // column of each entry
  const float* values = nullptr;
};

// The view of a compressed row-major float matrix (SparseOperator::Matrix).
inline CsrView csr_view(const Eigen::SparseMatrix<float, Eigen::RowMajor>& m) {
  return {m.rows(), m.cols(), m.outerIndexPtr(), m.innerIndexPtr(), m.valuePtr()};
}

// Sizes of one Chebyshev convolution call.
struct ChebConvDims {
  std::int64_t batch = 0;  // B, shapes
  std::int64_t n = 0;      // vertices of the level (L is n by n)
  std::int64_t c_in = 0;   // input channels
  std::int64_t c_out = 0;  // output channels
  int K = 1;               // Chebyshev terms (>= 1)
};

// Mesh resampling fused into a convolution, where it saves the dense products most of the work
// is in (the K C_in C_out multiply-adds per row):
//  - up: the convolution's input is U x for x (B, m, C_in), m = U.cols, n = U.rows (the decoder's
//    up-sampling, COMA's U). Since U x W_k = U (x W_k), the dense product runs on the m coarse
//    rows and the sparse work on the fine ones: s = sum_k T_k(L) U (x W_k) + b by Clenshaw, and
//    in the backward dW_k = x^T U^T T_k(L) g, dx = U^T sum_k T_k(L) g W_k^T.
//  - keep: the output is s at the rows keep[0 .. kept) only (COMA's down-sampling D, which
//    selects vertices): the K terms are expanded on all n rows, the dense product runs on the
//    kept rows, and the backward's dx scatters the kept rows' g W_k^T before Clenshaw.
// Either may be used alone (not both); {} is the plain convolution.
struct ChebResampling {
  const CsrView* up = nullptr;    // U (n x m): x holds m rows per shape
  const CsrView* up_t = nullptr;  // U^T (m x n), for the backward
  const int* keep = nullptr;      // kept row indices, each in [0, n)
  std::int64_t kept = 0;          // rows of y per shape
};

// y (B, n, C_out) = act(s), s = sum_k T_k(L) x W_k + b, act = ELU (alpha 1) when `elu`, else
// identity. x (B, n, C_in), weight (K, C_in, C_out) and bias (C_out), all contiguous. With ELU,
// `pre` (B, n, C_out; may be null) receives s for the backward. y must not alias x. With `r`,
// x is (B, m, C_in) (r.up) or y and pre are (B, r.kept, C_out) (r.keep).
void cheb_conv_forward(const ChebConvDims& d, const CsrView& L, const float* x, const float* weight,
                       const float* bias, bool elu, float* y, float* pre, geometry::SimdLevel simd,
                       const ChebResampling& r = {});

// Gradients of the forward above for the output gradient dy (B, n, C_out); with ELU, `pre` is
// the forward's s (ELU'(s) = 1 for s > 0, exp(s) otherwise: from s rather than from y = e^s - 1,
// which has lost the digits of e^s where s << 0). dx (B, n, C_in) may be null (not needed);
// dweight (K, C_in, C_out) and dbias (C_out) are overwritten. `r` as in the forward (x, dx
// and dy, pre take its row counts).
void cheb_conv_backward(const ChebConvDims& d, const CsrView& L, const float* x,
                        const float* weight, const float* pre, bool elu, const float* dy, float* dx,
                        float* dweight, float* dbias, geometry::SimdLevel simd,
                        const ChebResampling& r = {});

// y (B, M.rows, C) = M x per shape for x (B, M.cols, C): the mesh pooling of COMA (down- or
// up-sampling). The backward is the same product with M^T.
void sparse_pool(const CsrView& M, std::int64_t batch, std::int64_t channels, const float* x,
                 float* y, geometry::SimdLevel simd);

}  // namespace arapd::learn
