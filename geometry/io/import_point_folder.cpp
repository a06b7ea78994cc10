#include "geometry/io/import_point_folder.h"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/read_point_set.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

std::uint64_t uniform_below(std::mt19937_64& rng, std::uint64_t bound) {
  const std::uint64_t max = std::numeric_limits<std::uint64_t>::max();
  const std::uint64_t limit = max - max % bound;
  std::uint64_t r = 0;
  do {
    r = rng();
  } while (r >= limit);
  return r % bound;
}

// m of the indices 0..count-1, uniformly at random without replacement, ascending.
std::vector<Eigen::Index> choose_subset(Eigen::Index count, std::int64_t m, std::uint64_t seed,
                                        std::int64_t shape) {
  // splitmix64 of (seed, shape): decorrelated streams per shape.
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * static_cast<std::uint64_t>(shape + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  std::mt19937_64 rng(z ^ (z >> 31));
  std::vector<Eigen::Index> idx(static_cast<std::size_t>(count));
  std::iota(idx.begin(), idx.end(), 0);
  for (std::int64_t i = 0; i < m; ++i) {  // partial Fisher-Yates
    const auto j = i + static_cast<std::int64_t>(uniform_below(rng, count - i));
    std::swap(idx[i], idx[j]);
  }
  idx.resize(static_cast<std::size_t>(m));
  std::sort(idx.begin(), idx.end());
  return idx;
}

}  // namespace

ShapeCollection import_point_folder(const std::string& dir, const ImportOptions& options,
                                    const ImportPointFolderOptions& point_options) {
  if (!fs::is_directory(dir)) {
    throw InputError("import_point_folder: '" + dir + "' is not a folder");
  }
  if (point_options.num_points < 0) {
    throw InputError("import_point_folder: num_points must be >= 0");
  }
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    const std::string ext = detail::lower_extension(name);
    if (name.empty() || name[0] == '.' || entry.is_directory()) continue;
    if (ext == ".ply" || ext == ".xyz") files.push_back(entry.path());
  }
  if (files.empty())
    throw InputError("import_point_folder: '" + dir + "' has no .ply or .xyz files");
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.filename().string() < b.filename().string();
  });

  const auto S = static_cast<std::int64_t>(files.size());
  ShapeCollection c;
  c.manifest.kind = CollectionKind::kPoints;
  std::int64_t m = point_options.num_points;
  bool with_normals = false;
  const std::string first = files[0].filename().string();
  for (std::int64_t s = 0; s < S; ++s) {
    const std::string path = files[s].string();
    const PointSet p = read_point_set(path);
    const std::string where = "import_point_folder: '" + path + "'";
    const bool has_normals = p.N.rows() == p.P.rows() && p.P.rows() > 0;
    if (s == 0) {
      with_normals = has_normals;
      if (m == 0) m = p.P.rows();
      c.shapes = ShapeStack(S, m);
      if (with_normals) c.normals = ShapeStack(S, m);
    } else if (has_normals != with_normals) {
      throw InputError(where + (has_normals ? " has" : " has no") + " normals but '" + first +
                       "' (the first file)" + (with_normals ? " has" : " has none") +
                       "; expected all files with normals or all without");
    }
    if (point_options.num_points == 0 && p.P.rows() != m) {
      throw InputError(where + " has " + std::to_string(p.P.rows()) + " points, expected " +
                       std::to_string(m) + " as in '" + first +
                       "' (set num_points to subsample every cloud to a fixed count)");
    }
    if (p.P.rows() < m) {
      throw InputError(where + " has " + std::to_string(p.P.rows()) + " points, fewer than the " +
                       std::to_string(m) + " requested (num_points)");
    }
    auto out = c.shapes.shape(s);
    if (p.P.rows() == m) {
      out = p.P.cast<float>();
      if (with_normals) c.normals.shape(s) = p.N.cast<float>();
    } else {
      const auto subset = choose_subset(p.P.rows(), m, point_options.seed, s);
      for (std::int64_t i = 0; i < m; ++i) {
        out.row(i) = p.P.row(subset[i]).cast<float>();
        if (with_normals) c.normals.shape(s).row(i) = p.N.row(subset[i]).cast<float>();
      }
    }
    c.manifest.shape_names.push_back(files[s].filename().string());
  }
  if (point_options.num_points > 0) {
    c.manifest.attributes["subsample"] = "uniform random subset of " + std::to_string(m) +
                                         " points per cloud, seed " +
                                         std::to_string(point_options.seed);
  }
  detail::finish_import(c, options, detail::default_collection_name(dir),
                        "point folder '" + dir + "' (" + std::to_string(S) + " files, " + first +
                            " .. " + c.manifest.shape_names.back() + ")");
  return c;
}

}  // namespace arapd::geometry
