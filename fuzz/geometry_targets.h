#pragma once
// The parser targets of the libFuzzer harnesses (fuzz/fuzz_*.cpp, scripts/fuzz.sh), shared with
// the regression tests that replay every kept finding (tests/geometry/io/fuzz_regressions_test
// .cpp). The readers take file paths, so each input is written to a per-process temporary file
// first. An InputError is a correct refusal; anything else escapes to libFuzzer, which reports
// it like a crash, a leak, a hang or a sanitizer finding. A broken promise about what a reader
// returns traps.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "geometry/body/read_bvh.h"
#include "geometry/collection/shape_collection.h"
#include "geometry/core/error.h"
#include "geometry/core/file_util.h"
#include "geometry/io/import_md2.h"
#include "geometry/io/npy.h"
#include "geometry/io/read_mesh.h"
#include "geometry/io/read_point_set.h"
#include "geometry/mesh/icosphere.h"

namespace arapd::fuzz {
namespace fs = std::filesystem;
namespace g = arapd::geometry;

inline const fs::path& scratch() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("arapd-fuzz-" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

// Writes bytes to "<scratch>/<name>" and returns the path.
inline std::string write_input(const std::uint8_t* data, std::size_t size,
                               const std::string& name) {
  const std::string path = (scratch() / name).string();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// read_mesh on PLY (ASCII and binary), OBJ and OFF: the first byte picks the format.
inline int read_mesh(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kNames[] = {"input.ply", "input.obj", "input.off"};
  const std::string path = write_input(data + 1, size - 1, kNames[data[0] % 3]);
  try {
    const g::TriMesh mesh = g::read_mesh(path);
    if (mesh.F.size() > 0 && (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= mesh.V.rows()))
      __builtin_trap();
    if (!mesh.V.allFinite()) __builtin_trap();
  } catch (const g::InputError&) {
  }
  return 0;
}

// read_point_set on PLY and XYZ: the first byte picks the format.
inline int read_point_set(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string path =
      write_input(data + 1, size - 1, data[0] % 2 == 0 ? "input.ply" : "input.xyz");
  try {
    const g::PointSet p = g::read_point_set(path);
    if (!p.P.allFinite() || (p.N.size() > 0 && p.N.rows() != p.P.rows())) __builtin_trap();
  } catch (const g::InputError&) {
  }
  return 0;
}

// The .npy reader: header, dtypes, shapes, sizes.
inline int npy(const std::uint8_t* data, std::size_t size) {
  const std::string path = write_input(data, size, "input.npy");
  try {
    const g::NpyArray a = g::read_npy(path);
    std::size_t elements = 1;
    for (const std::int64_t d : a.shape) elements *= static_cast<std::size_t>(d);
    if (a.bytes.size() != elements * g::npy_dtype_size(a.dtype)) __builtin_trap();
  } catch (const g::InputError&) {
  }
  return 0;
}

// The BVH motion reader.
inline int bvh(const std::uint8_t* data, std::size_t size) {
  const std::string path = write_input(data, size, "input.bvh");
  try {
    g::read_bvh(path);
  } catch (const g::InputError&) {
  }
  return 0;
}

// MD2 import through assimp: frames to a mesh collection.
inline int md2(const std::uint8_t* data, std::size_t size) {
  const std::string path = write_input(data, size, "input.md2");
  try {
    g::import_md2(path);
  } catch (const g::InputError&) {
  }
  return 0;
}

// manifest.json or split.json (the first byte picks) in an otherwise valid dataset folder,
// written once.
inline int collection_json(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const fs::path dir = [] {
    const fs::path d = scratch() / "collection";
    fs::remove_all(d);
    g::ShapeCollection c;
    c.manifest.name = "fuzz";
    c.manifest.family = "sphere";
    c.manifest.units = "m";
    c.manifest.kind = g::CollectionKind::kMesh;
    c.template_mesh = g::icosphere(1);
    c.shapes.num_shapes = 2;
    c.shapes.num_points = c.template_mesh.V.rows();
    for (int s = 0; s < 2; ++s)
      for (Eigen::Index i = 0; i < c.template_mesh.V.rows(); ++i)
        for (int k = 0; k < 3; ++k)
          c.shapes.data.push_back(static_cast<float>((1 + s) * c.template_mesh.V(i, k)));
    c.split = g::make_split(2, 0.5, 1);
    g::write_shape_collection(d.string(), c);
    return d;
  }();
  const fs::path file = dir / (data[0] % 2 == 0 ? "manifest.json" : "split.json");
  const std::string valid = g::read_file_bytes(file.string());
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  try {
    g::read_shape_collection(dir.string());
  } catch (const g::InputError&) {
  }
  std::ofstream(file, std::ios::binary | std::ios::trunc) << valid;
  return 0;
}

}  // namespace arapd::fuzz
