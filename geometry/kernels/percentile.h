#pragma once
// Per-row percentiles of a float32 matrix (the p_c-th percentile of the residuals r_i in
// r_deform, paper section "Stage III").
//
// Definition (nearest rank): for a row of n values and p in [0, 100], the result is the k-th
// smallest value (1-based) with k = max(1, ceil(p / 100 * n)); p = 0 gives the minimum and
// p = 100 the maximum. No interpolation, so the result is always an element of the row.
// (p * n / 100 within 1e-9 relative of an integer counts as that integer, so p = 80, n = 6890
// gives k = 5512 despite 0.8 not being a binary fraction; the rule is percentile_rank in
// geometry/kernels/percentile_rank.h, which every backend uses.)
// Order: -inf < finite values < +inf < NaN (numpy.sort's order; NaNs of any sign or payload are
// equal). The result is NaN exactly when k lands in the NaN tail, i.e. k > n - (#NaN in row).
// -0.0 orders before +0.0.
//
// Algorithm: radix select on order-preserving 32-bit keys, 11 bits per pass over the key range
// actually present in the row (each pass keeps only the bucket holding rank k), then a small
// nth_element; OpenMP across rows.

#include <cstdint>

#include <Eigen/Core>

namespace arapd::geometry {

// values: rows by cols float32, row-major (row r at values + r * cols); p in [0, 100] (percent);
// out: rows floats. Throws InputError when cols < 1 (with rows > 0) or p is outside [0, 100]
// or NaN.
void percentile(const float* values, std::int64_t rows, std::int64_t cols, double p, float* out);

// Same for an Eigen row-major matrix; returns one value per row.
Eigen::VectorXf percentile(
    const Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>&
        values,
    double p);

}  // namespace arapd::geometry
