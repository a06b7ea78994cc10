#pragma once
// arapd-eval's reports of evaluations (learn/evaluation/evaluate.h): Table 1's layout as text,
// and every number as JSON. No LibTorch in this header.

#include <string>
#include <vector>

#include "learn/evaluation/evaluate.h"

namespace arapd::learn {

// `value` with `digits` decimals (printf's "%.*f"): how the table and the progress lines print
// seconds and correlations.
std::string fixed(double value, int digits = 3);

// Factor from data units to the reported unit of a metric ("e_r", "e_t": 1000 when
// paper_units; "d_W", "d_n": 100) and that unit's name ("mm", "cm", or the data's units).
double report_scale(const Evaluation& evaluation, const std::string& metric);
std::string report_unit(const Evaluation& evaluation, const std::string& metric);

// The table of Table 1's layout: a header with units, then one row per evaluation.
std::string format_table(const std::vector<Evaluation>& evaluations);
// Every number of the evaluations as JSON text (values in reported and data units, counts,
// units, seconds, checkpoint, samples, seed, per-shape values).
std::string evaluation_json(const std::vector<Evaluation>& evaluations,
                            const EvaluateOptions& options);

}  // namespace arapd::learn
