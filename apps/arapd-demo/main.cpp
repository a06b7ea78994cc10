// arapd-demo: every geometry kernel on one test shape (the last step of scripts/demo.sh, after
// training, sampling and evaluation). It makes a limb-like shape, a near-isometric bend of it and a
// non-isometric stretch of it, then runs every geometry kernel on them and writes the meshes plus a
// JSON summary. The point it shows is the paper's premise (section "Stage III"): ARAP scores tell
// an articulation (bend) from a distortion (stretch) of similar size.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/write_mesh.h"
#include "geometry/kernels/arap_energy.h"
#include "geometry/kernels/arap_hessian.h"
#include "geometry/kernels/chamfer_hausdorff.h"
#include "geometry/kernels/fit_rotations.h"
#include "geometry/kernels/marching_cubes.h"
#include "geometry/kernels/optimal_transport.h"
#include "geometry/kernels/percentile.h"
#include "geometry/kernels/r_deform.h"
#include "geometry/mesh/adjacency.h"
#include "geometry/mesh/enclosed_volume.h"
#include "geometry/mesh/genus0_check.h"
#include "geometry/mesh/icosphere.h"
#include "geometry/mesh/sample_surface.h"
#include "geometry/mesh/surface_area.h"
#include "geometry/mesh/validate_mesh.h"

namespace g = arapd::geometry;
namespace fs = std::filesystem;

namespace {

// An elongated ellipsoid along y: a stand-in for a limb (units: metres, 1 m long).
g::TriMesh limb(int frequency) {
  g::TriMesh m = g::icosphere(frequency);
  m.V.col(0) *= 0.12;
  m.V.col(1) *= 0.5;
  m.V.col(2) *= 0.12;
  return m;
}

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Bends the upper half about the z axis through the "joint" at y = 0: each vertex rotates by an
// angle that ramps up across the joint, so far from it the motion is rigid (an articulation).
g::MatrixX3d bend(const g::MatrixX3d& V, double degrees) {
  g::MatrixX3d out = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const double a = degrees * M_PI / 180.0 * smoothstep(-0.05, 0.05, V(i, 1));
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    out.row(i) = (R * V.row(i).transpose()).transpose();
  }
  return out;
}

// Stretches the upper half along y and thins it, with the same displacement budget as the bend.
g::MatrixX3d stretch(const g::MatrixX3d& V, double factor) {
  g::MatrixX3d out = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const double w = smoothstep(-0.05, 0.05, V(i, 1));
    out(i, 1) = V(i, 1) * (1 + (factor - 1) * w);
    out(i, 0) = V(i, 0) * (1 - 0.3 * w);
  }
  return out;
}

std::vector<float> to_float(const g::MatrixX3d& V) {
  std::vector<float> f(V.size());
  for (Eigen::Index i = 0; i < V.size(); ++i) f[i] = static_cast<float>(V.data()[i]);
  return f;
}

g::MatrixX3f to_float_matrix(const g::MatrixX3d& V) {
  return V.cast<float>();
}

struct ScoreSummary {
  double r_deform = 0;     // 80th percentile of r_i (metres)
  double mean_r = 0;       // mean r_i (metres)
  double arap_energy = 0;  // e(p, d) of the displacement (m^2)
  double rms_displacement = 0;
};

ScoreSummary score(const g::MatrixX3d& rest, const g::MatrixX3d& deformed,
                   const g::Adjacency& adj) {
  ScoreSummary s;
  const std::vector<float> p = to_float(rest), q = to_float(deformed);
  const g::Index n = static_cast<g::Index>(rest.rows());
  const g::ShapeStackView P{p.data(), 1, n}, Q{q.data(), 1, n};
  std::vector<float> residuals(n);
  g::fit_rotations(P, Q, {0}, adj, g::FitRotationsOptions{}, nullptr, residuals.data());
  for (float r : residuals) s.mean_r += r / n;
  s.r_deform = g::r_deform(P, Q, {{0}}, adj)[0];
  s.arap_energy = g::arap_energy(rest, deformed - rest, adj);
  s.rms_displacement = std::sqrt((deformed - rest).rowwise().squaredNorm().mean());
  return s;
}

// Signed distance of a torus around the y axis (major radius R, minor radius r).
g::ScalarGrid torus_grid(int res, double R, double r) {
  const double lo = -1.0, hi = 1.0;
  g::ScalarGrid grid(res, res, res,
                     g::grid_box_from_corners(Eigen::RowVector3d::Constant(lo),
                                              Eigen::RowVector3d::Constant(hi), res, res, res));
  for (g::Index i = 0; i < res; ++i) {
    for (g::Index j = 0; j < res; ++j) {
      for (g::Index k = 0; k < res; ++k) {
        const Eigen::RowVector3d x = grid.position(i, j, k);
        const double qx = std::hypot(x(0), x(2)) - R;
        grid.at(i, j, k) = static_cast<float>(std::hypot(qx, x(1)) - r);
      }
    }
  }
  return grid;
}

void write_text_atomically(const fs::path& path, const std::string& text) {
  arapd::geometry::write_file_atomically(path.string(), text);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "arapd-demo: make a limb-like shape, a bent (near-isometric) and a stretched copy, run the "
      "geometry kernels on them (validation, ARAP energy and Hessian, rotation fits, r_deform, "
      "Chamfer/Hausdorff, marching cubes, topology) and write the meshes and summary.json."};
  std::string out_dir = "out/demo";
  int frequency = 20;
  double degrees = 60;
  app.add_option("--out", out_dir, "output folder (created)")->capture_default_str();
  app.add_option("--frequency", frequency, "icosphere subdivision: 10 f^2 + 2 vertices")
      ->check(CLI::Range(2, 60))
      ->capture_default_str();
  app.add_option("--bend", degrees, "bend angle at the joint, degrees")
      ->check(CLI::Range(0.0, 120.0))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  omp_set_num_threads(static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));

  try {
    const auto t0 = std::chrono::steady_clock::now();
    fs::create_directories(out_dir);
    const g::TriMesh rest = limb(frequency);
    const g::Index n = static_cast<g::Index>(rest.V.rows());
    g::TriMesh bent{bend(rest.V, degrees), rest.F};
    // Match the stretch's displacement to the bend's, so the comparison is about kind, not size.
    const double bend_rms = std::sqrt((bent.V - rest.V).rowwise().squaredNorm().mean());
    double lo = 1.0, hi = 3.0;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      const double rms = std::sqrt((stretch(rest.V, mid) - rest.V).rowwise().squaredNorm().mean());
      (rms < bend_rms ? lo : hi) = mid;
    }
    g::TriMesh stretched{stretch(rest.V, 0.5 * (lo + hi)), rest.F};

    for (const g::TriMesh* m : {&rest, static_cast<const g::TriMesh*>(&bent),
                                static_cast<const g::TriMesh*>(&stretched)}) {
      g::validate_mesh(*m).throw_if_errors("arapd-demo shape");
    }
    g::write_mesh((fs::path(out_dir) / "rest.ply").string(), rest);
    g::write_mesh((fs::path(out_dir) / "bent.ply").string(), bent);
    g::write_mesh((fs::path(out_dir) / "stretched.ply").string(), stretched);

    const g::Adjacency adj = g::adjacency(rest.F, n);
    const Eigen::SparseMatrix<double> H = g::arap_hessian(rest.V, adj);
    const ScoreSummary sb = score(rest.V, bent.V, adj);
    const ScoreSummary ss = score(rest.V, stretched.V, adj);

    const g::ChamferHausdorff ch =
        g::chamfer_hausdorff(to_float_matrix(rest.V), to_float_matrix(bent.V));

    // Exact optimal transport between 400 surface samples of each shape (squared distances):
    // the d_W machinery at point level, independent of the vertex correspondence.
    const g::PointSet sa = g::sample_surface(rest, 400, {1});
    const g::PointSet sb_pts = g::sample_surface(bent, 400, {2});
    g::RowMatrixXd C(sa.P.rows(), sb_pts.P.rows());
    for (Eigen::Index i = 0; i < C.rows(); ++i) {
      C.row(i) = (sb_pts.P.rowwise() - sa.P.row(i)).rowwise().squaredNorm().transpose();
    }
    const g::OptimalTransport ot = g::optimal_transport(C);

    const g::ScalarGrid tgrid = torus_grid(96, 0.55, 0.2);
    const g::TriMesh torus = g::marching_cubes(tgrid);
    g::write_mesh((fs::path(out_dir) / "torus.ply").string(), torus);
    const g::Genus0Check torus_check = g::genus0_check(torus.F);
    const g::Genus0Check limb_check = g::genus0_check(rest.F);
    const double torus_area = g::surface_area(torus.V, torus.F);
    const double torus_volume = g::enclosed_volume(torus.V, torus.F);
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::ostringstream js;
    js << std::setprecision(6);
    auto score_json = [&](const ScoreSummary& s) {
      std::ostringstream o;
      o << std::setprecision(6) << "{\"r_deform_m\": " << s.r_deform
        << ", \"mean_r_m\": " << s.mean_r << ", \"arap_energy_m2\": " << s.arap_energy
        << ", \"rms_displacement_m\": " << s.rms_displacement << "}";
      return o.str();
    };
    js << "{\n  \"vertices\": " << n << ",\n  \"faces\": " << rest.F.rows()
       << ",\n  \"hessian\": {\"rows\": " << H.rows() << ", \"nonzeros\": " << H.nonZeros()
       << "},\n  \"bent\": " << score_json(sb) << ",\n  \"stretched\": " << score_json(ss)
       << ",\n  \"rest_vs_bent\": {\"chamfer_m\": " << ch.chamfer
       << ", \"hausdorff_m\": " << ch.hausdorff
       << "},\n  \"torus\": {\"vertices\": " << torus.V.rows() << ", \"faces\": " << torus.F.rows()
       << ", \"euler_characteristic\": " << torus_check.euler_characteristic
       << ", \"genus\": " << torus_check.genus << ", \"area\": " << torus_area
       << ", \"area_analytic\": " << 4 * M_PI * M_PI * 0.55 * 0.2
       << ", \"volume\": " << torus_volume
       << ", \"volume_analytic\": " << 2 * M_PI * M_PI * 0.55 * 0.2 * 0.2
       << "},\n  \"limb_is_genus0\": " << (limb_check.ok ? "true" : "false")
       << ",\n  \"seconds\": " << elapsed << "\n}\n";
    write_text_atomically(fs::path(out_dir) / "summary.json", js.str());

    std::cout << std::setprecision(4);
    std::cout << "arapd-demo: limb of " << n << " vertices, " << rest.F.rows() << " faces\n"
              << "  ARAP Hessian: " << H.rows() << " x " << H.cols() << ", " << H.nonZeros()
              << " nonzeros\n"
              << "  bend of " << degrees << " deg:   rms displacement " << sb.rms_displacement * 1e3
              << " mm, r_deform (p80) " << sb.r_deform * 1e3 << " mm, linearized ARAP energy "
              << sb.arap_energy << " m^2\n"
              << "  stretch (same rms): rms displacement " << ss.rms_displacement * 1e3
              << " mm, r_deform (p80) " << ss.r_deform * 1e3 << " mm, linearized ARAP energy "
              << ss.arap_energy << " m^2\n"
              << "  -> mean r_i: bend " << sb.mean_r * 1e3
              << " mm (only the joint deforms), stretch " << ss.mean_r * 1e3 << " mm\n"
              << "  rest vs bent: Chamfer " << ch.chamfer * 1e3 << " mm, Hausdorff "
              << ch.hausdorff * 1e3 << " mm; exact OT of 400 surface samples "
              << std::sqrt(ot.cost) * 1e3 << " mm (root mean squared transport distance)\n"
              << "  marching cubes torus (96^3): " << torus.V.rows() << " vertices, chi "
              << torus_check.euler_characteristic << ", genus " << torus_check.genus
              << ", genus-0 check: " << (torus_check.ok ? "ok" : torus_check.reason) << "\n"
              << "  limb genus-0 check: " << (limb_check.ok ? "ok" : limb_check.reason) << "\n"
              << "results in " << fs::absolute(out_dir).string()
              << "/ (rest.ply, bent.ply, stretched.ply, torus.ply, summary.json)\n";
  } catch (const g::InputError& e) {
    std::cerr << "arapd-demo: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "arapd-demo: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
