#pragma once
// The subcommands of arapd-data, one function each over the geometry library (DESIGN.md
// sections 4, 6 and 7). Each returns the process exit code; bad input is reported by throwing
// arapd::geometry::InputError (exit 2), anything else by std::exception (exit 1).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace arapd::data {

// arapd-data make human|animal
struct MakeArgs {
  std::string family;            // "human" or "animal"
  std::int64_t count = 200;      // shapes
  int vertices = 1500;           // template vertices
  std::uint64_t seed = 0;        // every random choice derives from it
  std::string poses = "motion";  // "motion" (BVH frames / gait cycles) or "random"
  std::string bvh;               // human: clip (empty: the library's default CMU clip)
  double height = 1.7;           // standing height of the template, metres
  double shape_sigma = 1.0;      // std-dev of the shape parameters beta
  double test_fraction = 0.1;    // share of test shapes in the stored split
  std::string out;               // dataset folder to write
  bool overwrite = false;        // replace an existing non-empty --out
};
int run_make(const MakeArgs& args);

// arapd-data import
struct ImportArgs {
  std::string in;                          // folder, .npy or .md2
  std::string out;                         // dataset folder to write
  std::string format = "auto";             // auto|obj-folder|npy|md2|points
  std::string template_mesh;               // npy: the mesh giving the connectivity
  std::optional<double> normalize_height;  // rescale so the mean height is this (metres)
  std::string up_axis = "y";               // axis of the height: x|y|z
  std::string name;                        // collection name (empty: the source's stem)
  std::string units = "as in source";      // units of the source coordinates
  double test_fraction = 0.1;              // share of test shapes in the stored split
  std::uint64_t seed = 0;                  // split seed (and point subsets)
  double weld_tolerance = 0.0;             // md2: corner welding cell size, source units
  std::int64_t points = 0;                 // points: points per shape (0: all, equal counts)
  bool overwrite = false;                  // replace an existing non-empty --out
};
int run_import(const ImportArgs& args);

// arapd-data points
struct PointsArgs {
  std::string in;          // mesh dataset folder
  std::string out;         // points dataset folder to write
  int points = 2048;       // samples per shape
  double noise = 0.0;      // Gaussian noise std-dev per axis, the data's units
  bool partial = false;    // keep the side visible from a random viewpoint per shape
  int views = 1;           // partial views per shape (cloud k * views + j: view j of shape k)
  std::uint64_t seed = 0;  // sampling seed
  bool overwrite = false;  // replace an existing non-empty --out
};
int run_points(const PointsArgs& args);

// arapd-data info DIR
int run_info(const std::string& dir);

// arapd-data validate DIR
int run_validate(const std::string& dir);

// arapd-data export
struct ExportArgs {
  std::string dir;             // dataset folder
  std::string format = "ply";  // ply|obj (meshes), ply|xyz (point clouds)
  std::string out;             // folder of one file per shape
  std::string shapes = "all";  // "all" or comma-separated indices and ranges "0,3,5-9"
  std::string split = "all";   // train|test|all
  bool binary = false;         // binary PLY
  bool overwrite = false;      // replace an existing non-empty --out
};
int run_export(const ExportArgs& args);

// ---- helpers shared by the subcommands (util.cpp) ----

// Throws InputError unless path can become an output folder: absent, an empty folder, or a
// folder when overwrite is set (checked before any work, so a doomed run fails fast), and not
// the same folder as input (when given).
void check_output_folder(const std::string& option, const std::string& path, bool overwrite,
                         const std::string& input = {});

// Creates the missing parent folders of an output path; unless keep() is called, removes the
// ones it created (when still empty) on destruction, so a failed run leaves nothing behind.
class ParentFolders {
 public:
  explicit ParentFolders(const std::string& path);
  ~ParentFolders();
  ParentFolders(const ParentFolders&) = delete;
  ParentFolders& operator=(const ParentFolders&) = delete;
  void keep() { keep_ = true; }

 private:
  std::vector<std::string> created_;  // deepest last
  bool keep_ = false;
};

// "all" -> every index in [0, count); else comma-separated indices and inclusive ranges
// ("0,3,5-9"). Throws InputError naming the option for malformed or out-of-range entries.
std::vector<std::int64_t> parse_shape_list(const std::string& option, const std::string& text,
                                           std::int64_t count);

// Whether the PLY file at path declares at least one face ("element face N", N > 0, in its
// header). False for a point-cloud PLY; throws InputError naming the file when the header
// cannot be read.
bool ply_has_faces(const std::string& path);

// The importer for `import --format auto` (DESIGN.md section 4; rules in docs/data.md):
// "obj-folder", "points", "npy" or "md2". Throws InputError naming the path when it cannot
// tell.
std::string detect_import_format(const std::string& path);

// "x" -> 0, "y" -> 1, "z" -> 2; InputError naming option otherwise.
int parse_axis(const std::string& option, const std::string& axis);

}  // namespace arapd::data
