#include "apps/arapd-report/galleries.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "geometry/core/error.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"
#include "geometry/kernels/chamfer_hausdorff.h"

namespace arapd::apps::report {
namespace fs = std::filesystem;
using geometry::InputError;

namespace {

std::string fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

// Mesh files stem_NNN.ply|obj of folder, by name.
std::vector<fs::path> numbered_meshes(const fs::path& folder, const std::string& stem) {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(folder)) {
    const std::string name = entry.path().filename().string();
    const std::string ext = entry.path().extension().string();
    if (entry.is_regular_file() && name.rfind(stem + "_", 0) == 0 &&
        (ext == ".ply" || ext == ".obj"))
      files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The one file stem.ply or stem.obj of folder; InputError when neither is there.
fs::path single_mesh(const fs::path& folder, const std::string& stem) {
  for (const char* ext : {".ply", ".obj"})
    if (fs::is_regular_file(folder / (stem + ext))) return folder / (stem + ext);
  throw InputError("'" + folder.string() + "' has no " + stem + ".ply or " + stem +
                   ".obj (arapd-sample --reconstruct writes both input and reconstruction)");
}

nlohmann::json view(const std::string& label, const std::string& role, int vertices, int faces) {
  return {{"label", label}, {"role", role}, {"vertices", vertices}, {"faces", faces}};
}

bool is_index(const nlohmann::json& value, const Dataset* data, std::int64_t& index) {
  std::string text = value.is_string()           ? value.get<std::string>()
                     : value.is_number_integer() ? std::to_string(value.get<std::int64_t>())
                                                 : "";
  if (text.empty() || !std::all_of(text.begin(), text.end(), ::isdigit)) return false;
  index = std::stoll(text);
  return data && index < data->collection.shapes.num_shapes;
}

geometry::MatrixX3d dataset_shape(const Dataset& data, std::int64_t index) {
  return data.collection.shapes.shape(index).cast<double>();
}

std::string shape_role(const Dataset& data, std::int64_t index) {
  const auto& test = data.collection.split.test;
  return std::find(test.begin(), test.end(), index) != test.end() ? "test" : "training";
}

void random_cells(nlohmann::json& gallery, const std::vector<fs::path>& files, const Dataset* data,
                  Payload& payload, std::vector<std::string>& notes) {
  std::vector<geometry::MatrixX3f> samples;
  std::vector<int> vertex_buffers, face_buffers;
  for (const fs::path& file : files) {
    const geometry::TriMesh mesh = geometry::read_mesh(file.string());
    samples.push_back(mesh.V.cast<float>());
    vertex_buffers.push_back(payload.add_vertices(mesh.V));
    face_buffers.push_back(payload.add_faces(mesh.F));
  }
  // The closest training shape by Chamfer distance and its Hausdorff distance: d_n's protocol
  // (docs/evaluation.md), here for the shapes of this folder.
  std::vector<std::int64_t> train;
  if (data) train = data->collection.split.train;
  std::vector<geometry::MatrixX3f> training;
  for (std::int64_t t : train) training.push_back(data->collection.shapes.shape(t));
  const bool nearest =
      !training.empty() && !samples.empty() && training.front().rows() == samples.front().rows();
  if (data && !nearest)
    notes.push_back("random samples of '" + gallery["folder"].get<std::string>() +
                    "': no nearest training shapes (no training shapes of the same vertex count)");
  geometry::RowMatrixXd chamfer;
  if (nearest)
    chamfer = geometry::chamfer_hausdorff(samples, training, geometry::ChamferMeasure::kChamfer);
  std::vector<int> nearest_buffer(training.size(), -1);
  for (std::size_t i = 0; i < files.size(); ++i) {
    nlohmann::json cell = {{"label", files[i].filename().string()},
                           {"views", nlohmann::json::array()}};
    cell["views"].push_back(view("sample", "sample", vertex_buffers[i], face_buffers[i]));
    if (nearest) {
      Eigen::Index j = 0;
      chamfer.row(static_cast<Eigen::Index>(i)).minCoeff(&j);
      const double hausdorff = geometry::chamfer_hausdorff(samples[i], training[j]).hausdorff;
      if (nearest_buffer[j] < 0)
        nearest_buffer[j] = payload.add_vertices(training[j].cast<double>());
      cell["views"].push_back(
          view("nearest training #" + std::to_string(train[j]) + ", d_H " +
                   fixed(hausdorff * data->length_scale, 1) + " " + data->length_unit,
               "nearest", nearest_buffer[j], payload.add_faces(data->collection.template_mesh.F)));
      cell["nearest"] = {{"index", train[j]}, {"hausdorff", hausdorff * data->length_scale}};
    }
    gallery["cells"].push_back(cell);
  }
  gallery["title"] = "Random samples";
  if (nearest) gallery["unit"] = data->length_unit;
}

void interpolation_cells(nlohmann::json& gallery, const std::vector<fs::path>& files,
                         const nlohmann::json& summary, const Dataset* data, Payload& payload) {
  // The two ends as the dataset has them (the strip starts and ends at their decoded codes).
  auto end_cell = [&](const char* key, const char* which) {
    std::int64_t index = 0;
    if (!summary.contains(key) || !is_index(summary[key], data, index)) return;
    const std::string role = shape_role(*data, index);
    nlohmann::json cell = {{"label", std::string(which) + ": " + role + " shape #" +
                                         std::to_string(index) + " (data)"},
                           {"end", which},
                           {"views", nlohmann::json::array()}};
    cell["views"].push_back(view(role + " #" + std::to_string(index), "training",
                                 payload.add_vertices(dataset_shape(*data, index)),
                                 payload.add_faces(data->collection.template_mesh.F)));
    gallery["cells"].push_back(cell);
  };
  end_cell("from", "A");
  const std::size_t n = files.size();
  for (std::size_t i = 0; i < n; ++i) {
    const geometry::TriMesh mesh = geometry::read_mesh(files[i].string());
    const double t = n > 1 ? double(i) / double(n - 1) : 0.0;
    nlohmann::json cell = {{"label", "t = " + fixed(t, 2)}, {"views", nlohmann::json::array()}};
    cell["views"].push_back(view(files[i].filename().string(), "interpolation",
                                 payload.add_vertices(mesh.V), payload.add_faces(mesh.F)));
    gallery["cells"].push_back(cell);
  }
  end_cell("to", "B");
  gallery["title"] = "Interpolation";
}

void reconstruction_cells(nlohmann::json& gallery, const fs::path& folder,
                          const nlohmann::json& summary, const Dataset* data, Payload& payload) {
  const geometry::TriMesh input = geometry::read_mesh(single_mesh(folder, "input").string());
  const geometry::TriMesh recon =
      geometry::read_mesh(single_mesh(folder, "reconstruction").string());
  const fs::path error_file = folder / "vertex_error.npy";
  if (!fs::is_regular_file(error_file))
    throw InputError("'" + folder.string() +
                     "' has no vertex_error.npy (arapd-sample --reconstruct writes it)");
  const std::vector<double> error = geometry::read_npy(error_file.string()).to_double();
  if (static_cast<Eigen::Index>(error.size()) != recon.V.rows())
    throw InputError("'" + error_file.string() + "' holds " + std::to_string(error.size()) +
                     " values, expected one per vertex of the reconstruction (" +
                     std::to_string(recon.V.rows()) + ")");
  const double scale = data ? data->length_scale : 1.0;
  const std::string unit = data ? data->length_unit : "data units";
  std::vector<float> scaled(error.size());
  double sum = 0, max = 0;
  for (std::size_t i = 0; i < error.size(); ++i) {
    scaled[i] = static_cast<float>(error[i] * scale);
    sum += scaled[i];
    max = std::max(max, double(scaled[i]));
  }
  const double mean = error.empty() ? 0.0 : sum / double(error.size());
  std::string label = "shape " + (summary.contains("shape") ? summary["shape"].dump() : "?");
  std::int64_t index = 0;
  if (summary.contains("shape") && is_index(summary["shape"], data, index))
    label = shape_role(*data, index) + " shape #" + std::to_string(index);
  nlohmann::json cell = {{"label", label + ": mean " + fixed(mean, 2) + " " + unit + ", max " +
                                       fixed(max, 2) + " " + unit},
                         {"folder", folder.string()},
                         {"mean_error", mean},
                         {"max_error", max},
                         {"views", nlohmann::json::array()}};
  cell["views"].push_back(
      view("input", "input", payload.add_vertices(input.V), payload.add_faces(input.F)));
  nlohmann::json coloured = view("reconstruction", "reconstruction", payload.add_vertices(recon.V),
                                 payload.add_faces(recon.F));
  coloured["error"] = payload.add_scalars(scaled);
  cell["views"].push_back(coloured);
  gallery["cells"].push_back(cell);
  gallery["title"] = "Reconstructions, coloured by per-vertex error";
  gallery["colorbar"] = {{"max", max}, {"unit", unit}};
}

}  // namespace

nlohmann::json read_sample_gallery(const fs::path& folder, const Dataset* data, Payload& payload,
                                   const GalleryOptions& options, std::vector<std::string>& notes) {
  if (!fs::is_directory(folder))
    throw InputError("--samples '" + folder.string() + "' does not exist or is not a folder");
  const fs::path summary_file = folder / "summary.json";
  if (!fs::is_regular_file(summary_file))
    throw InputError("--samples '" + folder.string() +
                     "' has no summary.json: not an output folder of arapd-sample");
  nlohmann::json summary;
  try {
    std::ifstream in(summary_file);
    summary = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError("'" + summary_file.string() + "' is not valid JSON: " + e.what());
  }
  const std::string mode = summary.value("mode", "");
  nlohmann::json gallery = {{"kind", mode},
                            {"folder", fs::absolute(folder).lexically_normal().string()},
                            {"summary", summary},
                            {"cells", nlohmann::json::array()}};
  auto capped = [&](std::vector<fs::path> files) {
    if (options.max_items > 0 && static_cast<int>(files.size()) > options.max_items) {
      notes.push_back("'" + folder.string() + "': showing the first " +
                      std::to_string(options.max_items) + " of " + std::to_string(files.size()) +
                      " shapes (--max-items)");
      files.resize(options.max_items);
    }
    return files;
  };
  if (mode == "random") {
    random_cells(gallery, capped(numbered_meshes(folder, "sample")), data, payload, notes);
  } else if (mode == "interpolate") {
    interpolation_cells(gallery, capped(numbered_meshes(folder, "interpolation")), summary, data,
                        payload);
  } else if (mode == "reconstruct") {
    reconstruction_cells(gallery, folder, summary, data, payload);
  } else {
    throw InputError("'" + summary_file.string() + "': \"mode\" is \"" + mode +
                     "\", expected random, interpolate or reconstruct");
  }
  if (gallery["cells"].empty())
    throw InputError("--samples '" + folder.string() + "' holds no shapes");
  return gallery;
}

void merge_reconstructions(nlohmann::json& galleries) {
  nlohmann::json merged = nlohmann::json::array();
  std::ptrdiff_t first = -1;  // index in merged of the first reconstruct gallery
  for (auto& gallery : galleries) {
    if (gallery["kind"] != "reconstruct" || first < 0) {
      if (gallery["kind"] == "reconstruct") first = static_cast<std::ptrdiff_t>(merged.size());
      merged.push_back(gallery);
      continue;
    }
    nlohmann::json& into = merged[first];
    for (auto& cell : gallery["cells"]) into["cells"].push_back(cell);
    into["colorbar"]["max"] =
        std::max(into["colorbar"]["max"].get<double>(), gallery["colorbar"]["max"].get<double>());
  }
  galleries = std::move(merged);
}

}  // namespace arapd::apps::report
