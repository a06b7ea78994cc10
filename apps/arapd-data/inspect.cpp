// The read-only subcommands: info (a summary of a dataset folder) and validate (every check
// the library has, reported as OK or a list of problems).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "commands.h"
#include "geometry/body/body_family.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/mesh/validate_mesh.h"

namespace arapd::data {

namespace fs = std::filesystem;
namespace g = arapd::geometry;

namespace {

constexpr char kBodyModelFile[] = "body_model.json";  // written by write_body_family

bool has_body_model(const g::ShapeCollection& c) {
  return std::find(c.extra_files.begin(), c.extra_files.end(), kBodyModelFile) !=
         c.extra_files.end();
}

std::string kind_name(g::CollectionKind kind) {
  return kind == g::CollectionKind::kMesh ? "mesh" : "points";
}

// "a, b, c" wrapped at about 100 columns, continuation lines indented.
std::string wrap_list(const std::vector<std::string>& items, std::size_t indent) {
  std::ostringstream out;
  std::size_t column = indent;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string item = items[i] + (i + 1 < items.size() ? "," : "");
    if (i > 0 && column + item.size() + 1 > 100) {
      out << "\n" << std::string(indent, ' ');
      column = indent;
    } else if (i > 0) {
      out << " ";
      ++column;
    }
    out << item;
    column += item.size();
  }
  return out.str();
}

// Joint rotation triples "J.rx, J.ry, J.rz" shown as "J.r{x,y,z}" (params.npy of the body
// families lists three axis-angle components per joint).
std::vector<std::string> compact_parameter_names(const std::vector<std::string>& names) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string& a = names[i];
    const std::string stem = a.size() > 3 ? a.substr(0, a.size() - 3) : std::string();
    if (!stem.empty() && a.compare(a.size() - 3, 3, ".rx") == 0 && i + 2 < names.size() &&
        names[i + 1] == stem + ".ry" && names[i + 2] == stem + ".rz") {
      out.push_back(stem + ".r{x,y,z}");
      i += 2;
    } else {
      out.push_back(a);
    }
  }
  return out;
}

// A summary of a problem found while checking a stored body model, or "" when it is fine.
std::string check_body_model(const std::string& dir, const g::ShapeCollection& c,
                             g::BodyModel* out) {
  try {
    g::BodyModel model = g::read_body_model(dir);
    model.check();
    const g::Index joints = model.skeleton.num_joints();
    const std::int64_t expected =
        3 * static_cast<std::int64_t>(joints) + model.num_shape_parameters();
    if (c.params.size() > 0 && c.params.cols() != expected) {
      return "'" + (fs::path(dir) / "params.npy").string() + "' has " +
             std::to_string(c.params.cols()) + " columns, expected " + std::to_string(expected) +
             " (3 x " + std::to_string(joints) + " joint rotations + " +
             std::to_string(model.num_shape_parameters()) + " shape parameters of the body model)";
    }
    if (out) *out = std::move(model);
    return {};
  } catch (const std::exception& e) {
    return e.what();
  }
}

}  // namespace

int run_info(const std::string& dir) {
  const g::ShapeCollection c = g::read_shape_collection(dir);
  const g::CollectionManifest& m = c.manifest;
  const bool mesh = m.kind == g::CollectionKind::kMesh;
  std::cout << "folder:      " << dir << "\n"
            << "name:        " << m.name << "\n"
            << "kind:        " << kind_name(m.kind) << "\n"
            << "family:      " << m.family << "\n"
            << "units:       " << m.units << "\n";
  if (!m.source.empty()) std::cout << "source:      " << m.source << "\n";
  std::cout << "shapes:      " << c.shapes.num_shapes << "\n";
  if (mesh) {
    std::cout << "vertices:    " << c.shapes.num_points << " per shape\n"
              << "faces:       " << c.template_mesh.F.rows() << "\n";
  } else {
    std::cout << "points:      " << c.shapes.num_points << " per shape"
              << (c.normals.empty() ? ", no normals" : ", with normals") << "\n";
  }
  std::cout << "split:       " << c.split.train.size() << " train, " << c.split.test.size()
            << " test (seed " << c.split.seed << ", test fraction " << c.split.test_fraction
            << ")\n";
  std::cout << "parameters:  " << m.parameter_names.size();
  if (!m.parameter_names.empty()) {
    std::cout << " (params.npy " << c.params.rows() << " x " << c.params.cols() << ")\n"
              << "             " << wrap_list(compact_parameter_names(m.parameter_names), 13);
  }
  std::cout << "\n";

  Eigen::RowVector3f lo = Eigen::RowVector3f::Constant(std::numeric_limits<float>::infinity());
  Eigen::RowVector3f hi = -lo;
  for (std::int64_t s = 0; s < c.shapes.num_shapes; ++s) {
    lo = lo.cwiseMin(c.shapes.shape(s).colwise().minCoeff());
    hi = hi.cwiseMax(c.shapes.shape(s).colwise().maxCoeff());
  }
  std::cout << std::setprecision(5) << "bounding box: min (" << lo(0) << ", " << lo(1) << ", "
            << lo(2) << "), max (" << hi(0) << ", " << hi(1) << ", " << hi(2) << "), size ("
            << hi(0) - lo(0) << ", " << hi(1) - lo(1) << ", " << hi(2) - lo(2) << ") " << m.units
            << " (all shapes)\n";
  if (m.normalization.applied) {
    std::cout << "normalized:  scale " << m.normalization.scale << " along "
              << static_cast<char>('x' + m.normalization.up_axis) << " to mean height "
              << m.normalization.target_height << " " << m.units << " (source units "
              << m.normalization.source_units << ")\n";
  }
  if (has_body_model(c)) {
    g::BodyModel model;
    const std::string problem = check_body_model(dir, c, &model);
    if (problem.empty()) {
      std::cout << "body model:  yes (" << kBodyModelFile << ": " << model.skeleton.num_joints()
                << " joints, " << model.num_shape_parameters() << " shape parameters, "
                << model.mesh.V.rows() << " vertices)\n";
    } else {
      std::cout << "body model:  present but invalid: " << problem << "\n";
    }
  } else {
    std::cout << "body model:  no\n";
  }
  for (const auto& [key, value] : m.attributes) {
    std::cout << "attribute:   " << key << " = " << value << "\n";
  }
  if (!c.extra_files.empty()) {
    std::cout << "other files: " << wrap_list(c.extra_files, 13) << "\n";
  }
  return 0;
}

int run_validate(const std::string& dir) {
  std::vector<std::string> problems, warnings;
  g::ShapeCollection c;
  try {
    c = g::read_shape_collection(dir);
  } catch (const g::InputError& e) {
    problems.push_back(e.what());
  }
  if (problems.empty()) {
    if (c.manifest.kind == g::CollectionKind::kMesh) {
      const g::MeshReport report = g::validate_mesh(c.template_mesh);
      const std::string context = "'" + (fs::path(dir) / "template.ply").string() + "'";
      for (const g::MeshIssue& issue : report.issues) {
        (issue.severity == g::Severity::kError ? problems : warnings)
            .push_back(context + ": " + issue.message);
      }
      if (!report.ok() && problems.empty()) problems.push_back(context + ": " + report.summary());
    }
    // Every coordinate finite (read_shape_collection checks too; this names each bad shape).
    auto check_finite = [&](const g::ShapeStack& stack, const std::string& file) {
      for (std::int64_t s = 0; s < stack.num_shapes; ++s) {
        const auto x = stack.shape(s);
        if (x.allFinite()) continue;
        Eigen::Index row = 0;
        for (; row < x.rows() && x.row(row).allFinite(); ++row) {
        }
        problems.push_back("'" + (fs::path(dir) / file).string() + "': shape " + std::to_string(s) +
                           " point " + std::to_string(row) +
                           " has a NaN/Inf coordinate, expected finite values");
      }
    };
    const bool mesh = c.manifest.kind == g::CollectionKind::kMesh;
    check_finite(c.shapes, mesh ? "vertices.npy" : "points.npy");
    if (!c.normals.empty()) check_finite(c.normals, "normals.npy");
    if (has_body_model(c)) {
      const std::string problem = check_body_model(dir, c, nullptr);
      if (!problem.empty()) problems.push_back(problem);
    }
  }
  for (const std::string& w : warnings) std::cout << "warning: " << w << "\n";
  if (problems.empty()) {
    std::cout << "OK: " << dir << " (" << c.shapes.num_shapes << " " << kind_name(c.manifest.kind)
              << " shapes of " << c.shapes.num_points << " points"
              << (has_body_model(c) ? ", body model" : "") << ")\n";
    return 0;
  }
  std::cerr << "arapd-data validate: " << dir << ": " << problems.size() << " problem"
            << (problems.size() == 1 ? "" : "s") << ":\n";
  for (const std::string& p : problems) std::cerr << "  " << p << "\n";
  return 2;
}

}  // namespace arapd::data
