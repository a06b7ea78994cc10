// arapd-report: an offline HTML report of a trained run (issue 21; docs/report.md): an
// interactive three.js viewer over galleries of arapd-sample's folders (random samples with
// their nearest training shapes, interpolations, reconstructions coloured by error), training
// curves of log.jsonl (Chart.js), the tables of arapd-eval --json, the run's config, data and
// timings; --png adds renders of the page made by headless Chromium.
// It reads files only (run folder, sample folders, eval JSON), never the learn/ layer. The folder
// is written under a temporary sibling name and renamed at the end, so a failure leaves none.
// Exit codes: 0 success, 2 bad input or usage, 1 other failures (a missing Chromium for --png).
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/arapd-report/galleries.h"
#include "apps/arapd-report/inputs.h"
#include "apps/arapd-report/payload.h"
#include "apps/arapd-report/png_render.h"
#include "apps/arapd-report/web_assets.h"
#include "apps/exit_codes.h"
#include "apps/number_checks.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"

namespace {
namespace fs = std::filesystem;
using arapd::geometry::InputError;
namespace report = arapd::apps::report;

struct Args {
  std::string run, out, data, title, js_dir = "/usr/share/javascript", chromium;
  std::vector<std::string> samples, evals, compare;
  report::GalleryOptions gallery;
  bool png = false, overwrite = false;
  int png_size = 384;
};

// A file the report copies from a Debian JavaScript package.
struct Vendored {
  const char* from;     // path under --js-dir
  const char* to;       // path in the report folder
  const char* package;  // the Debian package that installs it
};
constexpr Vendored kVendored[] = {
    {"three/three.min.js", "vendor/three.min.js", "libjs-three"},
    {"three/examples/js/controls/OrbitControls.js", "vendor/OrbitControls.js", "libjs-three"},
    {"chart.js/chart.min.js", "vendor/chart.min.js", "libjs-chart.js"},
};

// Where the other programs are: next to this one (build/apps/), for the suggested commands.
std::string program(const std::string& name) {
  std::error_code error;
  const fs::path self = fs::read_symlink("/proc/self/exe", error);
  return error ? name : (self.parent_path() / name).string();
}

std::string quoted(const std::string& path) {
  return path.find_first_of(" '\"$") == std::string::npos ? path : "'" + path + "'";
}

// What a section misses and the command that makes it.
nlohmann::json missing(const std::string& section, const std::string& reason,
                       const std::string& command) {
  return {{"section", section}, {"reason", reason}, {"command", command}};
}

nlohmann::json missing_sections(const Args& args, const nlohmann::json& galleries,
                                const report::Dataset* data) {
  auto has = [&](const char* kind) {
    for (const auto& g : galleries)
      if (g["kind"] == kind) return true;
    return false;
  };
  const fs::path base = fs::absolute(args.out).parent_path();
  const std::string run = quoted(args.run);
  const std::string again =
      "then add --samples " + quoted((base / "...").string()) + " to this arapd-report command";
  std::string test = "0";
  if (data && !data->collection.split.test.empty())
    test = std::to_string(data->collection.split.test.front());
  nlohmann::json out = nlohmann::json::array();
  if (!has("random"))
    out.push_back(missing("random", "no random samples (no --samples folder of mode random)",
                          program("arapd-sample") + " --run " + run + " --n 16 --seed 1 --out " +
                              quoted((base / "samples").string()) + "; " + again));
  if (!has("interpolate"))
    out.push_back(
        missing("interpolate", "no interpolation (no --samples folder of mode interpolate)",
                program("arapd-sample") + " --run " + run + " --interpolate 0 1 --steps 8 --out " +
                    quoted((base / "interpolation").string()) + "; " + again));
  if (!has("reconstruct"))
    out.push_back(
        missing("reconstruct", "no reconstructions (no --samples folder of mode reconstruct)",
                program("arapd-sample") + " --run " + run + " --reconstruct " + test + " --out " +
                    quoted((base / "reconstruction").string()) + "; " + again));
  if (args.evals.empty())
    out.push_back(missing("eval", "no evaluation (no --eval file)",
                          program("arapd-eval") + " --run " + run + " --samples 200 --json " +
                              quoted((base / "eval.json").string()) +
                              "; then add --eval with that file to this arapd-report command"));
  return out;
}

std::string now_text() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char text[64];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S", std::localtime(&t));
  return text;
}

void write_file(const fs::path& path, const std::string& text) {
  arapd::geometry::write_file_atomically(path.string(), text);
}

void copy_vendored(const Args& args, const fs::path& into) {
  fs::create_directories(into / "vendor");
  for (const Vendored& v : kVendored) {
    const fs::path from = fs::path(args.js_dir) / v.from;
    if (!fs::is_regular_file(from))
      throw std::runtime_error(from.string() + " is missing: install Debian's " + v.package +
                               " (scripts/install-deps.sh) or name its folder with --js-dir");
    write_file(into / v.to, arapd::geometry::read_file_bytes(from.string()));
  }
  // The licences travel with the copies.
  for (const char* package : {"libjs-three", "libjs-chart.js"}) {
    const fs::path copyright = fs::path("/usr/share/doc") / package / "copyright";
    if (fs::is_regular_file(copyright))
      write_file(into / "vendor" / (std::string(package) + ".copyright"),
                 arapd::geometry::read_file_bytes(copyright.string()));
  }
}

int run(const Args& args) {
  const fs::path out(args.out);
  if (fs::exists(out) && !args.overwrite && !(fs::is_directory(out) && fs::is_empty(out)))
    throw InputError("--out '" + args.out + "' exists and is not empty (use --overwrite)");
  if (args.png && report::find_chromium(args.chromium).empty())
    throw std::runtime_error(
        "--png needs headless Chromium and none was found (Debian: apt-get install chromium, or "
        "scripts/install-deps.sh; or name the program with --chromium)");
  if (!fs::is_directory(args.run))
    throw InputError("--run '" + args.run + "' does not exist or is not a folder");

  std::vector<std::string> notes;
  const fs::path data_dir =
      !args.data.empty() ? fs::path(args.data) : report::run_data_dir(args.run);
  const std::optional<report::Dataset> data = report::read_dataset(data_dir, notes);
  const report::Dataset* dataset = data ? &*data : nullptr;

  nlohmann::json runs = nlohmann::json::array();
  runs.push_back(report::read_run(args.run, dataset));
  for (const std::string& other : args.compare) {
    std::vector<std::string> ignored;
    const fs::path other_data = report::run_data_dir(other);
    const std::optional<report::Dataset> d =
        other_data == data_dir ? std::nullopt : report::read_dataset(other_data, ignored);
    runs.push_back(report::read_run(other, other_data == data_dir ? dataset : d ? &*d : nullptr));
  }

  report::Payload payload;
  nlohmann::json galleries = nlohmann::json::array();
  for (const std::string& folder : args.samples) {
    nlohmann::json gallery =
        report::read_sample_gallery(folder, dataset, payload, args.gallery, notes);
    const std::string summary_run = gallery["summary"].value("run", "");
    std::error_code error;
    // A relative path in summary.json is relative to where arapd-sample ran: compare only
    // when it resolves here.
    if (!summary_run.empty() && fs::exists(summary_run, error) &&
        !fs::equivalent(summary_run, args.run, error))
      notes.push_back("'" + folder + "' was sampled from the run '" + summary_run + "', not --run");
    galleries.push_back(std::move(gallery));
  }
  report::merge_reconstructions(galleries);
  int index = 0;
  for (auto& g : galleries) g["id"] = g["kind"].get<std::string>() + "_" + std::to_string(index++);

  nlohmann::json evals = nlohmann::json::array();
  for (const std::string& file : args.evals) evals.push_back(report::read_eval(file));

  nlohmann::json doc = {
      {"tool", "arapd-report"},
      {"format_version", 1},
      {"title",
       !args.title.empty() ? args.title : "arapd report: " + runs[0]["name"].get<std::string>()},
      {"generated", now_text()},
      {"length_unit", dataset ? dataset->length_unit : "data units"},
      {"length_scale", dataset ? dataset->length_scale : 1.0},
      {"runs", runs},
      {"galleries", galleries},
      {"evals", evals},
      {"missing", missing_sections(args, galleries, dataset)},
      {"notes", notes},
      {"buffers", payload.buffers()},
  };

  const fs::path parent = fs::absolute(out).parent_path();
  fs::create_directories(parent);
  const fs::path temporary = parent / ("." + out.filename().string() + ".tmp-arapd-report");
  fs::remove_all(temporary);
  fs::create_directories(temporary);
  int pngs = 0;
  try {
    for (const report::WebAsset& asset : report::web_assets())
      write_file(temporary / asset.name,
                 std::string(reinterpret_cast<const char*>(asset.data), asset.size));
    copy_vendored(args, temporary);
    // ensure_ascii and replacement of invalid UTF-8 (a config in another encoding) keep data.js
    // a valid script whatever the inputs hold.
    write_file(temporary / "data.js",
               "window.ARAPD_DATA = " +
                   doc.dump(-1, ' ', true, nlohmann::json::error_handler_t::replace) + ";\n");
    if (args.png) pngs = report::render_pngs(temporary, {args.chromium, args.png_size, 300});
    if (fs::exists(out)) fs::remove_all(out);
    fs::rename(temporary, out);
  } catch (...) {
    std::error_code ignored;
    fs::remove_all(temporary, ignored);
    throw;
  }
  int shapes = 0;
  for (const auto& g : galleries)
    for (const auto& c : g["cells"]) shapes += static_cast<int>(c["views"].size());
  for (const std::string& note : notes) std::cerr << "arapd-report: note: " << note << "\n";
  for (const auto& r : runs)
    for (const auto& note : r["log_notes"])
      std::cerr << "arapd-report: note: " << r["path"].get<std::string>() << ": "
                << note.get<std::string>() << "\n";
  std::cout << "wrote " << (fs::absolute(out) / "index.html").lexically_normal().string() << " ("
            << galleries.size() << " galleries, " << shapes << " shapes, " << payload.bytes() / 1024
            << " KiB of mesh data, " << evals.size() << " eval files, " << doc["missing"].size()
            << " sections missing";
  if (args.png) std::cout << "; " << pngs << " PNG files in png/";
  std::cout << ")\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arapd-report: an offline HTML report of a trained run (docs/report.md)."};
  app.footer(
      "Writes --out/index.html with data.js, the page's scripts and copies of three.js and "
      "Chart.js: open it from disk or any static server, no network needed. Sections whose "
      "inputs are not given are marked missing with the command that makes them.\nExit codes: 0 "
      "success, 2 bad input or usage, 1 other failures.");
  Args args;
  app.add_option("--run", args.run, "run folder written by arapd-train")->required();
  app.add_option("--out", args.out, "report folder to write (index.html inside)")->required();
  app.add_option("--samples", args.samples,
                 "arapd-sample output folders (random, --interpolate, --reconstruct; any number)")
      ->expected(1, -1);
  app.add_option("--eval", args.evals, "JSON files of arapd-eval --json (any number)")
      ->expected(1, -1);
  app.add_option("--compare", args.compare,
                 "more run folders: their curves, config and timings beside --run's")
      ->expected(1, -1);
  app.add_option("--data", args.data, "dataset folder (default: the run's, from run.json)");
  app.add_option("--title", args.title, "page title (default: arapd report: <run name>)");
  app.add_option("--max-items", args.gallery.max_items,
                 "shapes read per sample folder, the first by name (0: all)")
      ->check(arapd::apps::kNonNegative)
      ->capture_default_str();
  app.add_flag("--png", args.png,
               "also render every gallery item, a contact sheet and the curves as PNG (png/), "
               "with headless Chromium");
  app.add_option("--png-size", args.png_size, "pixels of each rendered view (square)")
      ->check(CLI::Range(64, 2048))
      ->capture_default_str();
  app.add_option("--chromium", args.chromium,
                 "browser program for --png (default: chromium on PATH)");
  app.add_option("--js-dir", args.js_dir,
                 "folder holding three/ and chart.js/ (Debian's libjs-three, libjs-chart.js)")
      ->capture_default_str();
  app.add_flag("--overwrite", args.overwrite, "replace an existing non-empty --out");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return arapd::apps::run_with_exit_codes("arapd-report: ", [&] { return run(args); });
}
