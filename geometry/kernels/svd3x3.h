#pragma once
// Branch-light singular value decomposition of 3x3 matrices in float32, one at a time or batched
// across matrices in structure-of-arrays layout (16 matrices per AVX-512 register or 8 per AVX2
// register, the instruction set chosen at run time).
//
// Algorithm (McAdams, Selle, Tamstorf, Teran, Sifakis 2011, "Computing the singular value
// decomposition of 3x3 matrices with minimal branching and elementary floating point
// operations"), written from the paper's description:
//   1. symmetric eigenanalysis of A^T A by 4 cyclic Jacobi sweeps with approximate Givens rotations
//      (half-angle tangent from the 2x2 block, no trigonometry), V accumulated as a quaternion;
//   2. B = A V, polished by one exact one-sided Jacobi sweep on its columns (our addition: it
//      makes small singular values accurate to eps |A| instead of eps |A| / gap), columns sorted
//      by decreasing norm with sign-consistent swaps (det V stays +1);
//   3. QR of B by three Givens rotations, U accumulated as a quaternion, sigma = diag(U^T A V).
// The input is scaled by its largest entry first, so any finite scale (1e-30 .. 1e30) works.
//
// Accuracy (float32, against Eigen::JacobiSVD in double; |A| = max |a_ij|): reconstruction
// max |U diag(sigma) V^T - A| <= 4e-6 |A| (median 3.2e-7 on random Gaussian matrices),
// |U^T U - I|, |V^T V - I| <= 1.5e-6, singular values within 2e-6 |A|. Errors are absolute in |A|:
// small singular values carry an error of order eps |A|, not eps sigma_k.

#include <cstdint>

#include <Eigen/Core>

#include "geometry/core/simd_level.h"

namespace arapd::geometry {

// A = U diag(sigma) V^T with U, V proper rotations (det = +1) and
// sigma(0) >= sigma(1) >= |sigma(2)|; sigma(2) carries the sign of det A (negative for
// reflections). A = 0 gives U = V = I (to rounding) and sigma = 0.
struct Svd3x3 {
  Eigen::Matrix3f U;
  Eigen::Vector3f sigma;
  Eigen::Matrix3f V;
};

// SVD of one 3x3 matrix (any units; sigma is in the units of A).
Svd3x3 svd3x3(const Eigen::Matrix3f& A);

// Batched SVD of count matrices in structure-of-arrays layout: a[3 * r + c][m] is entry (r, c) of
// matrix m (9 arrays of count floats each). Outputs use the same layout: u[3 * r + c][m],
// v[3 * r + c][m], and sigma[k][m] (3 arrays). Any output array set may be null (u == nullptr or
// v == nullptr or sigma == nullptr skips it). Output arrays must not alias input arrays.
// Runs at best_simd_level().
void svd3x3(std::int64_t count, const float* const a[9], float* const u[9], float* const sigma[3],
            float* const v[9]);

// The same at a forced level (tests and benchmarks of each path). Throws InputError when
// level > best_simd_level().
void svd3x3(std::int64_t count, const float* const a[9], float* const u[9], float* const sigma[3],
            float* const v[9], SimdLevel level);

}  // namespace arapd::geometry
