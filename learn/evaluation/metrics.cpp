#include "learn/evaluation/metrics.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <numeric>
#include <string>

#include "geometry/core/error.h"
#include "geometry/kernels/optimal_transport.h"

namespace arapd::learn {
using geometry::Index;
using geometry::InputError;
using geometry::MatrixX3d;

namespace {

void check_corresponding(const char* what, const std::vector<MatrixX3d>& a,
                         const std::vector<MatrixX3d>& b) {
  if (a.empty() || a.size() != b.size())
    throw InputError(std::string(what) + ": " + std::to_string(a.size()) + " and " +
                     std::to_string(b.size()) + " shapes, expected the same non-zero count");
  for (std::size_t s = 0; s < a.size(); ++s)
    if (a[s].rows() != b[s].rows() || a[s].rows() == 0)
      throw InputError(std::string(what) + ": shape " + std::to_string(s) + " has " +
                       std::to_string(a[s].rows()) + " and " + std::to_string(b[s].rows()) +
                       " vertices, expected the same non-zero count");
}

}  // namespace

double mean_vertex_error(const std::vector<MatrixX3d>& a, const std::vector<MatrixX3d>& b) {
  check_corresponding("mean_vertex_error", a, b);
  double sum = 0;
  std::int64_t count = 0;
  for (std::size_t s = 0; s < a.size(); ++s) {
    sum += (a[s] - b[s]).rowwise().norm().sum();
    count += a[s].rows();
  }
  return sum / static_cast<double>(count);
}

double max_vertex_error(const std::vector<MatrixX3d>& a, const std::vector<MatrixX3d>& b) {
  check_corresponding("max_vertex_error", a, b);
  double largest = 0;
  for (std::size_t s = 0; s < a.size(); ++s)
    largest = std::max(largest, (a[s] - b[s]).rowwise().norm().maxCoeff());
  return largest;
}

geometry::ShapeStack to_shape_stack(const std::vector<MatrixX3d>& shapes) {
  const std::int64_t n = shapes.empty() ? 0 : shapes.front().rows();
  geometry::ShapeStack stack(static_cast<std::int64_t>(shapes.size()), n);
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    if (shapes[s].rows() != n)
      throw InputError("to_shape_stack: shape " + std::to_string(s) + " has " +
                       std::to_string(shapes[s].rows()) + " points, shape 0 has " +
                       std::to_string(n));
    stack.shape(static_cast<std::int64_t>(s)) = shapes[s].cast<float>();
  }
  return stack;
}

std::vector<Index> closest_columns(const geometry::RowMatrixXd& cost) {
  std::vector<Index> closest(static_cast<std::size_t>(cost.rows()), 0);
  for (Eigen::Index i = 0; i < cost.rows(); ++i) {
    Eigen::Index j = 0;
    cost.row(i).minCoeff(&j);  // first minimum: ties go to the lower column
    closest[static_cast<std::size_t>(i)] = static_cast<Index>(j);
  }
  return closest;
}

double wasserstein_distance(const geometry::RowMatrixXd& cost) {
  geometry::OptimalTransportOptions options;
  options.want_plan = false;
  return geometry::optimal_transport(cost, options).cost;
}

WassersteinResult wasserstein_distance(gpu::Backend& backend,
                                       const geometry::ShapeStackView& generated,
                                       const geometry::ShapeStackView& training) {
  if (generated.num_shapes < 1 || training.num_shapes < 1)
    throw InputError("d_W: " + std::to_string(generated.num_shapes) + " generated and " +
                     std::to_string(training.num_shapes) +
                     " training shapes, expected at least one of each");
  using Clock = std::chrono::steady_clock;
  WassersteinResult result;
  const auto start = Clock::now();
  result.cost = backend.chamfer_hausdorff(generated, training, geometry::ChamferMeasure::kChamfer);
  const auto costed = Clock::now();
  geometry::OptimalTransportOptions options;
  options.want_plan = false;
  const geometry::OptimalTransport ot = geometry::optimal_transport(result.cost, options);
  result.cost_seconds = std::chrono::duration<double>(costed - start).count();
  result.ot_seconds = std::chrono::duration<double>(Clock::now() - costed).count();
  result.distance = ot.cost;
  result.ot_rounds = ot.rounds;
  result.closest = closest_columns(result.cost);
  return result;
}

std::vector<double> nearest_shape_hausdorff(gpu::Backend& backend,
                                            const geometry::ShapeStackView& generated,
                                            const geometry::ShapeStackView& training,
                                            const std::vector<Index>& closest) {
  if (static_cast<std::int64_t>(closest.size()) != generated.num_shapes)
    throw InputError("d_n: " + std::to_string(closest.size()) + " closest indices for " +
                     std::to_string(generated.num_shapes) + " generated shapes");
  std::vector<geometry::ShapePair> pairs(closest.size());
  for (std::size_t s = 0; s < closest.size(); ++s) {
    if (closest[s] < 0 || closest[s] >= training.num_shapes)
      throw InputError("d_n: closest index " + std::to_string(closest[s]) + " of shape " +
                       std::to_string(s) + " is outside the " +
                       std::to_string(training.num_shapes) + " training shapes");
    pairs[s] = {static_cast<Index>(s), closest[s]};
  }
  std::vector<double> hausdorff;
  hausdorff.reserve(pairs.size());
  if (pairs.empty()) return hausdorff;
  for (const auto& r : backend.chamfer_hausdorff(generated, training, pairs))
    hausdorff.push_back(r.hausdorff);
  return hausdorff;
}

// Paper appendix "Parametric Fitting of SMPL and SMAL Models", "Mesh Fitting": e_t is the
// Hausdorff distance between a synthetic shape and its reconstruction by the body model.
std::vector<double> template_fit_errors(gpu::Backend& backend, const geometry::BodyModel& model,
                                        const std::vector<MatrixX3d>& shapes,
                                        const std::vector<Eigen::VectorXd>& init,
                                        const geometry::BodyFitOptions& options, int threads,
                                        std::vector<geometry::BodyFit>* fits) {
  if (init.size() != shapes.size())
    throw InputError("e_t: " + std::to_string(init.size()) + " initial parameter vectors for " +
                     std::to_string(shapes.size()) + " shapes");
  std::vector<geometry::BodyFit> result(shapes.size());
  std::exception_ptr error;
  const int count = threads > 0 ? threads : omp_get_max_threads();
  const auto num_shapes = static_cast<std::int64_t>(shapes.size());
  // fit_body_model parallelizes its finite-difference Jacobian over parameters, but its LM
  // solves and evaluations are serial: with at least as many shapes as threads, one shape per
  // thread keeps every core busy, and the fits' own regions then run serially inside (nested
  // OpenMP regions are inactive by default), so threads are never oversubscribed. With fewer
  // shapes than threads the fits run one after another, each on all threads.
  const bool across_shapes = num_shapes >= count && count > 1;
#pragma omp parallel for schedule(dynamic, 1) num_threads(count) if (across_shapes)
  for (std::int64_t s = 0; s < num_shapes; ++s) {
    try {
      result[static_cast<std::size_t>(s)] = geometry::fit_body_model(
          model, shapes[static_cast<std::size_t>(s)], init[static_cast<std::size_t>(s)], options);
    } catch (...) {
#pragma omp critical(arapd_template_fit_error)
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  std::vector<MatrixX3d> fitted;
  fitted.reserve(result.size());
  for (const auto& fit : result) fitted.push_back(fit.vertices);
  const geometry::ShapeStack a = to_shape_stack(shapes);
  const geometry::ShapeStack b = to_shape_stack(fitted);
  std::vector<Index> same(shapes.size());
  std::iota(same.begin(), same.end(), 0);
  std::vector<double> e_t = nearest_shape_hausdorff(backend, a.view(), b.view(), same);
  if (fits) *fits = std::move(result);
  return e_t;
}

}  // namespace arapd::learn
