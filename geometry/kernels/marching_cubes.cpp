#include "geometry/kernels/marching_cubes.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <sstream>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "geometry/core/error.h"
#include "geometry/kernels/marching_cubes_table.h"

namespace arapd::geometry {
namespace {

// Sign bits are packed 64 samples per word along k: bit b of word w of row (i, j) is set when
// sample (i, j, 64 w + b) is inside. Padding bits past nz are zero (outside).
using Word = std::uint64_t;
constexpr int kWordBits = 64;

// Portable popcount (C++17 has no std::popcount and the default x86-64 target has no POPCNT
// instruction, where __builtin_popcountll becomes a library call).
inline int popcount(Word x) {
  x = x - ((x >> 1) & 0x5555555555555555ull);
  x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
  x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
  return static_cast<int>((x * 0x0101010101010101ull) >> 56);
}

inline int lowest_bit(Word x) {
  return __builtin_ctzll(x);
}

// Bits of the samples below position b of a word.
inline Word below(int b) {
  return (Word{1} << b) - 1;
}

// The per-call geometry of the bit grid.
struct Layout {
  Index nx, ny, nz;
  std::int64_t rows;  // nx * ny sample rows along k
  int words;          // words per row
  // Valid positions of z edges and of cubes along k: k <= nz - 2, per word.
  std::vector<Word> k_valid;
};

Layout make_layout(const ScalarGridView& g) {
  Layout L{g.nx,
           g.ny,
           g.nz,
           static_cast<std::int64_t>(g.nx) * g.ny,
           static_cast<int>((g.nz + kWordBits - 1) / kWordBits),
           {}};
  L.k_valid.assign(L.words, 0);
  for (Index k = 0; k + 1 < g.nz; ++k) L.k_valid[k / kWordBits] |= Word{1} << (k % kWordBits);
  return L;
}

// Writes the sign bits of one row of nz samples into words out[0 .. W). Returns false when a
// sample is NaN or infinite (x - x is NaN exactly then; OR-ing bit patterns keeps a NaN a NaN).
bool classify_row(const float* v, Index nz, float iso, Word* out, int words) {
  bool finite = true;
#if defined(__SSE2__)
  const __m128 iso4 = _mm_set1_ps(iso);
  __m128 acc = _mm_setzero_ps();
#endif
  for (int w = 0; w < words; ++w) {
    const Index k0 = static_cast<Index>(w) * kWordBits;
    const Index k1 = std::min<Index>(nz, k0 + kWordBits);
    Word word = 0;
    Index k = k0;
#if defined(__SSE2__)
    for (; k + 4 <= k1; k += 4) {
      const __m128 x = _mm_loadu_ps(v + k);
      acc = _mm_or_ps(acc, _mm_sub_ps(x, x));
      word |= static_cast<Word>(_mm_movemask_ps(_mm_cmplt_ps(x, iso4))) << (k - k0);
    }
#endif
    for (; k < k1; ++k) {
      finite = finite && std::isfinite(v[k]);
      word |= static_cast<Word>(v[k] < iso) << (k - k0);
    }
    out[w] = word;
  }
#if defined(__SSE2__)
  finite = finite && _mm_movemask_ps(_mm_cmpunord_ps(acc, acc)) == 0;
#endif
  return finite;
}

// Bits at positions k + 1 of a row, aligned to position k.
inline Word shifted(const Word* row, int w, int words) {
  return (row[w] >> 1) | (w + 1 < words ? row[w + 1] << (kWordBits - 1) : Word{0});
}

// Per row, four counts in this order: crossed x, y and z edges, then triangles of the cube row.
constexpr int kCounts = 4;

// The (row offset, axis, k offset) of each cube edge relative to the cube's lower row, and the
// bit-list index (below) each edge reads from. The eight lists of a cube row (i, j) are
// x edges of rows (i, j), (i, j + 1); y edges of rows (i, j), (i + 1, j); z edges of rows (i, j),
// (i + 1, j), (i, j + 1), (i + 1, j + 1).
struct EdgeRef {
  int list;
  int dk;
};
constexpr std::array<EdgeRef, kCubeEdges> kEdgeRef = {{
    {0, 0},
    {1, 0},
    {0, 1},
    {1, 1},  // x edges, m = dy | dz << 1
    {2, 0},
    {3, 0},
    {2, 1},
    {3, 1},  // y edges, m = dx | dz << 1
    {4, 0},
    {5, 0},
    {6, 0},
    {7, 0},  // z edges, m = dx | dy << 1
}};

// A slab gets at least this many samples: waking a thread costs more than classifying fewer.
constexpr std::int64_t kMinSamplesPerChunk = std::int64_t{1} << 17;

// How one slab reads per-row data: its own rows (and, after the first pass, all rows) from the
// shared array, the up to ny + 1 rows after its end from private halo copies. Counting and
// generating a row needs rows r + 1, r + ny and r + ny + 1; with halos no slab waits for another
// (no barrier inside a parallel region, which matters on a loaded 2-core machine).
template <typename T>
struct SlabRows {
  const T* shared;   // row r at shared + r * stride
  std::int64_t end;  // rows >= end come from halo
  const T* halo;     // row r at halo + (r - end) * stride
  int stride;

  const T* operator()(std::int64_t r) const {
    return r < end ? shared + r * stride : halo + (r - end) * stride;
  }
};

class Extractor {
 public:
  Extractor(const ScalarGridView& g, float iso) : g_(g), iso_(iso), L_(make_layout(g)) {}

  TriMesh run(int threads) {
    TriMesh mesh;
    if (L_.nx < 2 || L_.ny < 2 || L_.nz < 2) {
      mesh.V.resize(0, 3);
      mesh.F.resize(0, 3);
      return mesh;
    }
    marching_cubes_table();  // generated here, outside parallel code, on first use
    const int W = L_.words;
    bits_.assign(static_cast<std::size_t>(L_.rows) * W, 0);
    counts_.assign(static_cast<std::size_t>(L_.rows) * kCounts, 0);
    first_.assign(static_cast<std::size_t>(L_.rows) * kCounts, 0);
    // Fixed contiguous slabs of rows, so the scan does not depend on how OpenMP schedules.
    const std::int64_t max_chunks =
        std::min<std::int64_t>(L_.nx, g_.num_values() / kMinSamplesPerChunk);
    const int chunks =
        static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(threads, max_chunks)));
    auto chunk_begin = [&](int c) {
      return L_.rows * c / chunks;
    };
    auto halo_end = [&](int c) {
      return std::min<std::int64_t>(L_.rows, chunk_begin(c + 1) + L_.ny + 1);
    };
    std::vector<std::array<std::int64_t, 2>> chunk_total(chunks + 1, {0, 0});
    bool finite = true;

    // (1) classify: sign bits of the slab's samples (and of its halo rows); (2) count crossed
    // edges and triangles per row.
#pragma omp parallel for schedule(static) num_threads(chunks) reduction(&& : finite)
    for (int c = 0; c < chunks; ++c) {
      const std::int64_t b = chunk_begin(c), e = chunk_begin(c + 1), he = halo_end(c);
      std::vector<Word> halo(static_cast<std::size_t>(he - e) * W);
      for (std::int64_t r = b; r < e; ++r) {
        finite = classify_row(g_.values + r * L_.nz, L_.nz, iso_, &bits_[r * W], W) && finite;
      }
      for (std::int64_t r = e; r < he; ++r) {
        classify_row(g_.values + r * L_.nz, L_.nz, iso_, &halo[(r - e) * W], W);
      }
      const SlabRows<Word> bits{bits_.data(), e, halo.data(), W};
      std::array<std::int64_t, 2> total{0, 0};
      for (std::int64_t r = b; r < e; ++r) {
        count_row(r, bits);
        const Index* n = &counts_[r * kCounts];
        total[0] += std::int64_t{n[0]} + n[1] + n[2];
        total[1] += n[3];
      }
      chunk_total[c + 1] = total;
    }
    if (!finite) throw_non_finite();

    // (3) exclusive scan: serial over slabs, then within each slab (and its halo) in parallel.
    for (int c = 0; c < chunks; ++c) {
      chunk_total[c + 1][0] += chunk_total[c][0];
      chunk_total[c + 1][1] += chunk_total[c][1];
    }
    const std::int64_t num_vertices = chunk_total[chunks][0];
    const std::int64_t num_triangles = chunk_total[chunks][1];
    constexpr std::int64_t kMaxIndex = std::numeric_limits<Index>::max();
    if (num_vertices > kMaxIndex || num_triangles > kMaxIndex) {
      throw InputError("marching_cubes: the surface of this " + size_string() + " grid has " +
                       std::to_string(num_vertices) + " vertices and " +
                       std::to_string(num_triangles) +
                       " triangles, more than the 2^31 - 1 an Index holds");
    }
    mesh.V.resize(num_vertices, 3);
    mesh.F.resize(num_triangles, 3);

    // (4) generate vertices and triangles at their scanned indices.
#pragma omp parallel for schedule(static) num_threads(chunks)
    for (int c = 0; c < chunks; ++c) {
      const std::int64_t b = chunk_begin(c), e = chunk_begin(c + 1), he = halo_end(c);
      std::vector<Index> halo(static_cast<std::size_t>(he - e) * kCounts);
      std::int64_t v = chunk_total[c][0], t = chunk_total[c][1];
      for (std::int64_t r = b; r < he; ++r) {
        Index* first = r < e ? &first_[r * kCounts] : &halo[(r - e) * kCounts];
        const Index* n = &counts_[r * kCounts];
        for (int a = 0; a < 3; ++a) {
          first[a] = static_cast<Index>(v);
          v += n[a];
        }
        first[3] = static_cast<Index>(t);
        t += n[3];
      }
      const SlabRows<Word> bits{bits_.data(), L_.rows, nullptr, W};
      const SlabRows<Index> firsts{first_.data(), e, halo.data(), kCounts};
      std::vector<Word> scratch(static_cast<std::size_t>(16) * W);
      for (std::int64_t r = b; r < e; ++r) {
        write_vertices(r, bits, mesh.V);
        write_triangles(r, bits, firsts, mesh.F, scratch);
      }
    }
    return mesh;
  }

 private:
  // Crossed-edge mask of word w of row r along axis (the caller checks the axis is valid).
  Word crossing(std::int64_t r, int axis, int w, const SlabRows<Word>& bits) const {
    const Word* b = bits(r);
    switch (axis) {
      case 0:
        return b[w] ^ bits(r + L_.ny)[w];
      case 1:
        return b[w] ^ bits(r + 1)[w];
      default:
        return (b[w] ^ shifted(b, w, L_.words)) & L_.k_valid[w];
    }
  }

  // Cubes of cube row r that are neither all inside nor all outside, word w.
  Word mixed_cubes(std::int64_t r, int w, const SlabRows<Word>& bits) const {
    const int W = L_.words;
    const Word* b0 = bits(r);
    const Word* b1 = bits(r + L_.ny);
    const Word* b2 = bits(r + 1);
    const Word* b3 = bits(r + L_.ny + 1);
    const Word all = b0[w] & b1[w] & b2[w] & b3[w];
    const Word any = b0[w] | b1[w] | b2[w] | b3[w];
    const Word all_next =
        shifted(b0, w, W) & shifted(b1, w, W) & shifted(b2, w, W) & shifted(b3, w, W);
    const Word any_next =
        shifted(b0, w, W) | shifted(b1, w, W) | shifted(b2, w, W) | shifted(b3, w, W);
    return ~(all & all_next) & (any | any_next) & L_.k_valid[w];
  }

  // Case number of cube (i, j, k) of cube row r (corner numbering of marching_cubes_table.h).
  int cube_case(std::int64_t r, Index k, const SlabRows<Word>& bits) const {
    const int w0 = k / kWordBits, b0 = k % kWordBits;
    const int w1 = (k + 1) / kWordBits, b1 = (k + 1) % kWordBits;
    const std::int64_t rows[4] = {r, r + L_.ny, r + 1, r + L_.ny + 1};  // corners dx | dy << 1
    int code = 0;
    for (int q = 0; q < 4; ++q) {
      const Word* b = bits(rows[q]);
      code |= static_cast<int>((b[w0] >> b0) & 1) << q;
      code |= static_cast<int>((b[w1] >> b1) & 1) << (q + 4);
    }
    return code;
  }

  void count_row(std::int64_t r, const SlabRows<Word>& bits) {
    const Index i = static_cast<Index>(r / L_.ny), j = static_cast<Index>(r % L_.ny);
    const bool has_x = i + 1 < L_.nx, has_y = j + 1 < L_.ny;
    Index* n = &counts_[r * kCounts];
    n[0] = n[1] = n[2] = n[3] = 0;
    for (int w = 0; w < L_.words; ++w) {
      if (has_x) n[0] += popcount(crossing(r, 0, w, bits));
      if (has_y) n[1] += popcount(crossing(r, 1, w, bits));
      n[2] += popcount(crossing(r, 2, w, bits));
    }
    if (!has_x || !has_y) return;
    const MarchingCubesTable& table = marching_cubes_table();
    for (int w = 0; w < L_.words; ++w) {
      for (Word m = mixed_cubes(r, w, bits); m; m &= m - 1) {
        n[3] += table.num_triangles[cube_case(r, w * kWordBits + lowest_bit(m), bits)];
      }
    }
  }

  void write_vertices(std::int64_t r, const SlabRows<Word>& bits, MatrixX3d& V) const {
    const Index i = static_cast<Index>(r / L_.ny), j = static_cast<Index>(r % L_.ny);
    const bool has_axis[3] = {i + 1 < L_.nx, j + 1 < L_.ny, true};
    const std::int64_t next_sample[3] = {static_cast<std::int64_t>(L_.ny) * L_.nz, L_.nz, 1};
    const float* row = g_.values + r * L_.nz;
    const Eigen::RowVector3d& o = g_.box.origin;
    const Eigen::RowVector3d& h = g_.box.spacing;
    const double iso = iso_;
    Index out = first_[r * kCounts];
    for (int a = 0; a < 3; ++a) {
      if (!has_axis[a]) continue;
      for (int w = 0; w < L_.words; ++w) {
        for (Word m = crossing(r, a, w, bits); m; m &= m - 1) {
          const Index k = w * kWordBits + lowest_bit(m);
          const double v0 = row[k], v1 = row[k + next_sample[a]];
          // v0 and v1 lie on different sides of iso (one < iso <= other), so v1 != v0 and t is in
          // [0, 1]; t is 0 or 1 exactly when an end equals iso.
          const double t = (iso - v0) / (v1 - v0);
          double p[3] = {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)};
          p[a] += t;
          V(out, 0) = o[0] + h[0] * p[0];
          V(out, 1) = o[1] + h[1] * p[1];
          V(out, 2) = o[2] + h[2] * p[2];
          ++out;
        }
      }
    }
  }

  // scratch holds, for the eight edge lists of the cube row, each word's crossing mask and first
  // vertex index (2 * 8 * W words).
  void write_triangles(std::int64_t r, const SlabRows<Word>& bits, const SlabRows<Index>& firsts,
                       MatrixX3i& F, std::vector<Word>& scratch) const {
    // No triangles: also every row on the high x or y boundary, which has no cube row.
    if (counts_[r * kCounts + 3] == 0) return;
    const int W = L_.words;
    const std::int64_t list_row[8] = {r, r + 1, r, r + L_.ny, r, r + L_.ny, r + 1, r + L_.ny + 1};
    const int list_axis[8] = {0, 0, 1, 1, 2, 2, 2, 2};
    Word* mask = scratch.data();
    Word* base = scratch.data() + 8 * W;
    for (int l = 0; l < 8; ++l) {
      Index v = firsts(list_row[l])[list_axis[l]];
      for (int w = 0; w < W; ++w) {
        mask[l * W + w] = crossing(list_row[l], list_axis[l], w, bits);
        base[l * W + w] = static_cast<Word>(v);
        v += popcount(mask[l * W + w]);
      }
    }
    auto vertex = [&](int e, Index k) {
      const EdgeRef ref = kEdgeRef[e];
      const Index pos = k + ref.dk;
      const int w = pos / kWordBits, b = pos % kWordBits;
      return static_cast<Index>(base[ref.list * W + w]) +
             popcount(mask[ref.list * W + w] & below(b));
    };
    const MarchingCubesTable& table = marching_cubes_table();
    Index out = firsts(r)[3];
    for (int w = 0; w < W; ++w) {
      for (Word m = mixed_cubes(r, w, bits); m; m &= m - 1) {
        const Index k = w * kWordBits + lowest_bit(m);
        const int code = cube_case(r, k, bits);
        const std::int8_t* tri = table.triangles[code].data();
        for (int t = 0; t < table.num_triangles[code]; ++t, ++out) {
          F(out, 0) = vertex(tri[3 * t + 0], k);
          F(out, 1) = vertex(tri[3 * t + 1], k);
          F(out, 2) = vertex(tri[3 * t + 2], k);
        }
      }
    }
  }

  std::string size_string() const {
    return std::to_string(L_.nx) + "x" + std::to_string(L_.ny) + "x" + std::to_string(L_.nz);
  }

  [[noreturn]] void throw_non_finite() const {
    for (Index i = 0; i < L_.nx; ++i) {
      for (Index j = 0; j < L_.ny; ++j) {
        for (Index k = 0; k < L_.nz; ++k) {
          const float x = g_.at(i, j, k);
          if (!std::isfinite(x)) {
            std::ostringstream s;
            s << "marching_cubes: grid value [" << i << ", " << j << ", " << k << "] of the "
              << size_string() << " grid is " << x << "; expected a finite float";
            throw InputError(s.str());
          }
        }
      }
    }
    throw InputError("marching_cubes: grid holds a non-finite value");
  }

  const ScalarGridView& g_;
  const float iso_;
  const Layout L_;
  std::vector<Word> bits_;     // rows * words sign bits
  std::vector<Index> counts_;  // rows * kCounts: crossed x, y, z edges and triangles per row
  std::vector<Index> first_;   // rows * kCounts: first index of each of those, after the scan
};

void check_grid(const ScalarGridView& g, float iso) {
  if (g.nx < 0 || g.ny < 0 || g.nz < 0) {
    throw InputError("marching_cubes: grid size " + std::to_string(g.nx) + "x" +
                     std::to_string(g.ny) + "x" + std::to_string(g.nz) +
                     " has a negative extent; expected nx, ny, nz >= 0");
  }
  if (g.num_values() > 0 && g.values == nullptr) {
    throw InputError("marching_cubes: grid values are null for a non-empty grid");
  }
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(g.box.origin[a])) {
      throw InputError("marching_cubes: box origin is not finite; expected finite coordinates");
    }
    if (!(std::isfinite(g.box.spacing[a]) && g.box.spacing[a] > 0)) {
      std::ostringstream s;
      s << "marching_cubes: box spacing along axis " << a << " is " << g.box.spacing[a]
        << "; expected a finite value > 0";
      throw InputError(s.str());
    }
  }
  if (!std::isfinite(iso)) throw InputError("marching_cubes: iso value is not finite");
}

// Grids up to this many samples run one per thread in the batched form.
constexpr std::int64_t kSmallGrid = 64 * 64 * 64;

int resolve_threads(const MarchingCubesOptions& options) {
  return options.num_threads > 0 ? options.num_threads : std::max(1, omp_get_max_threads());
}

}  // namespace

TriMesh marching_cubes(const ScalarGridView& grid, float iso, const MarchingCubesOptions& options) {
  check_grid(grid, iso);
  return Extractor(grid, iso).run(resolve_threads(options));
}

std::vector<TriMesh> marching_cubes(const std::vector<ScalarGridView>& grids, float iso,
                                    const MarchingCubesOptions& options) {
  for (std::size_t s = 0; s < grids.size(); ++s) {
    try {
      check_grid(grids[s], iso);
    } catch (const InputError& e) {
      throw InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  const int threads = resolve_threads(options);
  const int n = static_cast<int>(grids.size());
  std::vector<TriMesh> meshes(grids.size());
  // Small grids: one grid per thread (row slabs of a small grid give little work per thread).
  const bool per_grid = threads > 1 && n >= 2 &&
                        std::all_of(grids.begin(), grids.end(),
                                    [](const auto& g) { return g.num_values() <= kSmallGrid; });
  if (!per_grid) {
    for (int s = 0; s < n; ++s) {
      try {
        meshes[s] = Extractor(grids[s], iso).run(threads);
      } catch (const InputError& e) {
        throw InputError("grid " + std::to_string(s) + ": " + e.what());
      }
    }
    return meshes;
  }
  // Exceptions must not leave an OpenMP region: keep the first (lowest grid index) and rethrow.
  std::vector<std::exception_ptr> errors(grids.size());
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int s = 0; s < n; ++s) {
    try {
      meshes[s] = Extractor(grids[s], iso).run(1);
    } catch (...) {
      errors[s] = std::current_exception();
    }
  }
  for (int s = 0; s < n; ++s) {
    if (!errors[s]) continue;
    try {
      std::rethrow_exception(errors[s]);
    } catch (const InputError& e) {
      throw InputError("grid " + std::to_string(s) + ": " + e.what());
    }
  }
  return meshes;
}

}  // namespace arapd::geometry
