#pragma once
// The correlations of arapd-eval's corr (paper Fig. 4: r_deform against e_t).

#include <vector>

namespace arapd::learn {

// 1-based ranks with ties sharing the average of the ranks they span (Spearman's convention).
std::vector<double> average_ranks(const std::vector<double>& x);
// Pearson's correlation coefficient; NaN when fewer than 2 values or a vector is constant.
// Throws InputError when the sizes differ.
double pearson(const std::vector<double>& x, const std::vector<double>& y);
// Spearman's rank correlation: Pearson of average_ranks (ties by average rank).
double spearman(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace arapd::learn
