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

#include <immintrin.h>

#include "geometry/core/error.h"
#include "geometry/core/simd_level.h"
#include "geometry/kernels/marching_cubes_table.h"

namespace arapd::geometry {
namespace {

// Sign bits are packed 64 samples per word along k: bit b of word w of row (i, j) is set when
// sample (i, j, 64 w + b) is inside. Padding bits past nz are zero (outside).
using Word = std::uint64_t;
constexpr int kWordBits = 64;

// Bits of the samples below position b of a word (one BZHI with BMI2).
[[gnu::always_inline]] inline Word below(int b) {
  return (Word{1} << b) - 1;
}

// Population count: the POPCNT instruction where kPopcnt (the copies compiled for it; the builtin
// is expanded where it is inlined), else a bit-parallel sum: the default x86-64 target has no
// POPCNT, and there the builtin is a library call.
template <bool kPopcnt>
[[gnu::always_inline]] inline int popcount(Word x) {
  if constexpr (!kPopcnt) {
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return static_cast<int>((x * 0x0101010101010101ull) >> 56);
  } else {
    return __builtin_popcountll(x);
  }
}

[[gnu::always_inline]] inline int lowest_bit(Word x) {
  return __builtin_ctzll(x);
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

// Classification, one copy per instruction set: writes the sign bits of rows [r0, r1) (nz
// samples each, at values + r * nz) into out[(r - r0) * words ...]. Returns false when a sample
// is NaN or infinite (x - x is NaN exactly then; OR-ing bit patterns keeps a NaN a NaN).
bool classify_rows_generic(const float* values, std::int64_t r0, std::int64_t r1, Index nz,
                           float iso, Word* out, int words) {
  bool finite = true;
#if defined(__SSE2__)
  const __m128 iso4 = _mm_set1_ps(iso);
  __m128 acc = _mm_setzero_ps();
#endif
  for (std::int64_t r = r0; r < r1; ++r) {
    const float* v = values + r * nz;
    Word* row = out + (r - r0) * words;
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
      row[w] = word;
    }
  }
#if defined(__SSE2__)
  finite = finite && _mm_movemask_ps(_mm_cmpunord_ps(acc, acc)) == 0;
#endif
  return finite;
}

__attribute__((target("avx2,popcnt,bmi,bmi2"))) bool classify_rows_avx2(const float* values,
                                                                        std::int64_t r0,
                                                                        std::int64_t r1, Index nz,
                                                                        float iso, Word* out,
                                                                        int words) {
  bool finite = true;
  const __m256 iso8 = _mm256_set1_ps(iso);
  __m256 acc = _mm256_setzero_ps();
  for (std::int64_t r = r0; r < r1; ++r) {
    const float* v = values + r * nz;
    Word* row = out + (r - r0) * words;
    for (int w = 0; w < words; ++w) {
      const Index k0 = static_cast<Index>(w) * kWordBits;
      const Index k1 = std::min<Index>(nz, k0 + kWordBits);
      Word word = 0;
      Index k = k0;
      for (; k + 8 <= k1; k += 8) {
        const __m256 x = _mm256_loadu_ps(v + k);
        acc = _mm256_or_ps(acc, _mm256_sub_ps(x, x));
        word |= static_cast<Word>(
                    static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(x, iso8, _CMP_LT_OQ))))
                << (k - k0);
      }
      for (; k < k1; ++k) {
        finite = finite && std::isfinite(v[k]);
        word |= static_cast<Word>(v[k] < iso) << (k - k0);
      }
      row[w] = word;
    }
  }
  return finite && _mm256_movemask_ps(_mm256_cmp_ps(acc, acc, _CMP_UNORD_Q)) == 0;
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,popcnt,bmi,bmi2"))) bool
classify_rows_avx512(const float* values, std::int64_t r0, std::int64_t r1, Index nz, float iso,
                     Word* out, int words) {
  const __m512 iso16 = _mm512_set1_ps(iso);
  __m512 acc = _mm512_setzero_ps();
  for (std::int64_t r = r0; r < r1; ++r) {
    const float* v = values + r * nz;
    Word* row = out + (r - r0) * words;
    for (int w = 0; w < words; ++w) {
      const Index k0 = static_cast<Index>(w) * kWordBits;
      const Index k1 = std::min<Index>(nz, k0 + kWordBits);
      Word word = 0;
      for (Index k = k0; k < k1; k += 16) {
        // Lanes past k1 load nothing (zero, finite) and give no bit.
        const __mmask16 lanes =
            k + 16 <= k1 ? __mmask16{0xffff} : static_cast<__mmask16>(below(k1 - k));
        const __m512 x = _mm512_maskz_loadu_ps(lanes, v + k);
        acc = _mm512_or_ps(acc, _mm512_sub_ps(x, x));
        word |= static_cast<Word>(_mm512_mask_cmp_ps_mask(lanes, x, iso16, _CMP_LT_OQ)) << (k - k0);
      }
      row[w] = word;
    }
  }
  return _mm512_cmp_ps_mask(acc, acc, _CMP_UNORD_Q) == 0;
}

bool classify_rows(SimdLevel level, const float* values, std::int64_t r0, std::int64_t r1, Index nz,
                   float iso, Word* out, int words) {
  switch (level) {
    case SimdLevel::kAvx512:
      return classify_rows_avx512(values, r0, r1, nz, iso, out, words);
    case SimdLevel::kAvx2:
      return classify_rows_avx2(values, r0, r1, nz, iso, out, words);
    case SimdLevel::kDefault:
      break;
  }
  return classify_rows_generic(values, r0, r1, nz, iso, out, words);
}

// Bits at positions k + 1 of a row, aligned to position k.
[[gnu::always_inline]] inline Word shifted(const Word* row, int w, int words) {
  return (row[w] >> 1) | (w + 1 < words ? row[w + 1] << (kWordBits - 1) : Word{0});
}

// Per row, four counts in this order: crossed x, y and z edges, then triangles of the cube row.
constexpr int kCounts = 4;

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

// The grid and the per-row arrays one call works on.
struct Work {
  const ScalarGridView& g;
  float iso;
  Layout L;
  std::vector<Index> counts;  // rows * kCounts: crossed x, y, z edges and triangles per row
  std::vector<Index> first;   // rows * kCounts: first index of each of those, after the scan
};

// Word w of a cube row: the sign bits of its four corner rows q = dx | dy << 1 (rows (i, j),
// (i + 1, j), (i, j + 1), (i + 1, j + 1)) at k (c) and at k + 1 (n), and the cubes that are
// neither all inside nor all outside.
struct CubeWord {
  Word c[4], n[4];
  Word mixed;

  // Case number of the cube at bit b (corner numbering of marching_cubes_table.h).
  [[gnu::always_inline]] int code(int b) const {
    int code = 0;
    for (int q = 0; q < 4; ++q) {
      code |= static_cast<int>((c[q] >> b) & 1) << q;
      code |= static_cast<int>((n[q] >> b) & 1) << (q + 4);
    }
    return code;
  }
};

[[gnu::always_inline]] inline CubeWord cube_word(const Word* const rows[4], int w,
                                                 const Layout& L) {
  CubeWord cw;
  Word all = ~Word{0}, any = 0;
  for (int q = 0; q < 4; ++q) {
    cw.c[q] = rows[q][w];
    cw.n[q] = shifted(rows[q], w, L.words);
    all &= cw.c[q] & cw.n[q];
    any |= cw.c[q] | cw.n[q];
  }
  cw.mixed = ~all & any & L.k_valid[w];
  return cw;
}

// Pass (2) over rows [b, e) of a slab: crossed edges per axis (popcounts of XORs of neighbouring
// masks) and triangles of each cube row (the case table summed over its mixed cubes).
template <bool kPopcnt>
[[gnu::always_inline]] inline void count_rows_body(Work& work, std::int64_t b, std::int64_t e,
                                                   const SlabRows<Word>& bits) {
  const Layout& L = work.L;
  const int W = L.words;
  const MarchingCubesTable& table = marching_cubes_table();
  for (std::int64_t r = b; r < e; ++r) {
    const Index i = static_cast<Index>(r / L.ny), j = static_cast<Index>(r % L.ny);
    const bool has_x = i + 1 < L.nx, has_y = j + 1 < L.ny;
    const Word* row = bits(r);
    const Word* row_x = has_x ? bits(r + L.ny) : row;  // XOR with itself: no crossings
    const Word* row_y = has_y ? bits(r + 1) : row;
    Index* n = &work.counts[r * kCounts];
    int nx = 0, ny = 0, nz = 0, nt = 0;
    for (int w = 0; w < W; ++w) {
      nx += popcount<kPopcnt>(row[w] ^ row_x[w]);
      ny += popcount<kPopcnt>(row[w] ^ row_y[w]);
      nz += popcount<kPopcnt>((row[w] ^ shifted(row, w, W)) & L.k_valid[w]);
    }
    if (has_x && has_y) {
      const Word* const corners[4] = {row, row_x, row_y, bits(r + L.ny + 1)};
      for (int w = 0; w < W; ++w) {
        const CubeWord cw = cube_word(corners, w, L);
        for (Word m = cw.mixed; m; m &= m - 1) nt += table.num_triangles[cw.code(lowest_bit(m))];
      }
    }
    n[0] = nx;
    n[1] = ny;
    n[2] = nz;
    n[3] = nt;
  }
}

// Pass (4) over rows [b, e): each crossed edge's vertex and each cube row's triangles, at the
// indices the scan gave them. `masks` holds, for the eight edge lists of a cube row, each word's
// crossing mask and first vertex index (2 * 8 * W words).
template <bool kPopcnt>
[[gnu::always_inline]] inline void generate_rows_body(const Work& work, std::int64_t b,
                                                      std::int64_t e, const SlabRows<Word>& bits,
                                                      const SlabRows<Index>& firsts, MatrixX3d& V,
                                                      MatrixX3i& F, Word* masks) {
  const Layout& L = work.L;
  const int W = L.words;
  const MarchingCubesTable& table = marching_cubes_table();
  const Eigen::RowVector3d& o = work.g.box.origin;
  const Eigen::RowVector3d& h = work.g.box.spacing;
  const double iso = work.iso;
  const std::int64_t next_sample[3] = {static_cast<std::int64_t>(L.ny) * L.nz, L.nz, 1};
  double* vertices = V.data();  // row-major: vertex v at 3 v
  Index* triangles = F.data();
  for (std::int64_t r = b; r < e; ++r) {
    const Index i = static_cast<Index>(r / L.ny), j = static_cast<Index>(r % L.ny);
    const bool has_x = i + 1 < L.nx, has_y = j + 1 < L.ny;
    const Word* row = bits(r);
    const Word* row_x = has_x ? bits(r + L.ny) : row;
    const Word* row_y = has_y ? bits(r + 1) : row;

    // Vertices: x, y, then z edges of the row, each in k order.
    const float* values = work.g.values + r * L.nz;
    Index out = firsts(r)[0];
    for (int a = 0; a < 3; ++a) {
      const Word* other = a == 0 ? row_x : row_y;
      for (int w = 0; w < W; ++w) {
        const Word crossed =
            a < 2 ? row[w] ^ other[w] : (row[w] ^ shifted(row, w, W)) & L.k_valid[w];
        for (Word m = crossed; m; m &= m - 1) {
          const Index k = w * kWordBits + lowest_bit(m);
          const double v0 = values[k], v1 = values[k + next_sample[a]];
          // v0 and v1 lie on different sides of iso (one < iso <= other), so v1 != v0 and t is
          // in [0, 1]; t is 0 or 1 exactly when an end equals iso.
          const double t = (iso - v0) / (v1 - v0);
          double p[3] = {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)};
          p[a] += t;
          double* x = vertices + 3 * static_cast<std::int64_t>(out++);
          x[0] = o[0] + h[0] * p[0];
          x[1] = o[1] + h[1] * p[1];
          x[2] = o[2] + h[2] * p[2];
        }
      }
    }

    // Triangles. No triangles: also every row on the high x or y boundary (no cube row).
    if (work.counts[r * kCounts + 3] == 0) continue;
    // The eight edge lists of cube row (i, j): x edges of rows (i, j), (i, j + 1); y edges of
    // rows (i, j), (i + 1, j); z edges of rows (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1).
    const std::int64_t list_row[8] = {r, r + 1, r, r + L.ny, r, r + L.ny, r + 1, r + L.ny + 1};
    const int list_axis[8] = {0, 0, 1, 1, 2, 2, 2, 2};
    Word* mask = masks;
    Word* base = masks + 8 * W;
    for (int l = 0; l < 8; ++l) {
      const Word* lr = bits(list_row[l]);
      const Word* partner = list_axis[l] == 0 ? bits(list_row[l] + L.ny) : bits(list_row[l] + 1);
      Index v = firsts(list_row[l])[list_axis[l]];
      for (int w = 0; w < W; ++w) {
        const Word m =
            list_axis[l] < 2 ? lr[w] ^ partner[w] : (lr[w] ^ shifted(lr, w, W)) & L.k_valid[w];
        mask[l * W + w] = m;
        base[l * W + w] = static_cast<Word>(v);
        v += popcount<kPopcnt>(m);
      }
    }
    const Word* const corners[4] = {row, row_x, row_y, bits(r + L.ny + 1)};
    Index t = firsts(r)[3];
    for (int w = 0; w < W; ++w) {
      const CubeWord cw = cube_word(corners, w, L);
      const Word* mw = mask + w;
      const Word* bw = base + w;
      for (Word m = cw.mixed; m; m &= m - 1) {
        const int bit = lowest_bit(m);
        const Word lower = below(bit);
        // Vertex index of each list at k, then of the cube's 12 edges (table order): an edge at
        // k + 1 is the next vertex of its list when the list crosses at k (word ends included).
        Index at[8];
        for (int l = 0; l < 8; ++l) {
          at[l] = static_cast<Index>(bw[l * W]) + popcount<kPopcnt>(mw[l * W] & lower);
        }
        auto next = [&](int l) {
          return at[l] + static_cast<Index>((mw[l * W] >> bit) & 1);
        };
        const Index edge[kCubeEdges] = {at[0],   at[1],   next(0), next(1), at[2], at[3],
                                        next(2), next(3), at[4],   at[5],   at[6], at[7]};
        const int code = cw.code(bit);
        const std::int8_t* tri = table.triangles[code].data();
        for (int q = 0; q < table.num_triangles[code]; ++q, ++t) {
          Index* f = triangles + 3 * static_cast<std::int64_t>(t);
          f[0] = edge[tri[3 * q + 0]];
          f[1] = edge[tri[3 * q + 1]];
          f[2] = edge[tri[3 * q + 2]];
        }
      }
    }
  }
}

// Passes (2) and (4) in two copies: the baseline x86-64 one and one with POPCNT and BMI1/2 (the
// avx2 and avx512 paths: every CPU with AVX2 has them). They are bit arithmetic with no vectors, so
// AVX-512 would add nothing; and their target has no FMA, so the vertex positions round exactly as
// the documented formula (and the baseline copy) does.
void count_rows_generic(Work& work, std::int64_t b, std::int64_t e, const SlabRows<Word>& bits) {
  count_rows_body<false>(work, b, e, bits);
}
__attribute__((target("popcnt,bmi,bmi2"))) void count_rows_bits(Work& work, std::int64_t b,
                                                                std::int64_t e,
                                                                const SlabRows<Word>& bits) {
  count_rows_body<true>(work, b, e, bits);
}

void count_rows(SimdLevel level, Work& work, std::int64_t b, std::int64_t e,
                const SlabRows<Word>& bits) {
  if (level == SimdLevel::kDefault) return count_rows_generic(work, b, e, bits);
  count_rows_bits(work, b, e, bits);
}

void generate_rows_generic(const Work& work, std::int64_t b, std::int64_t e,
                           const SlabRows<Word>& bits, const SlabRows<Index>& firsts, MatrixX3d& V,
                           MatrixX3i& F, Word* masks) {
  generate_rows_body<false>(work, b, e, bits, firsts, V, F, masks);
}
__attribute__((target("popcnt,bmi,bmi2"))) void generate_rows_bits(
    const Work& work, std::int64_t b, std::int64_t e, const SlabRows<Word>& bits,
    const SlabRows<Index>& firsts, MatrixX3d& V, MatrixX3i& F, Word* masks) {
  generate_rows_body<true>(work, b, e, bits, firsts, V, F, masks);
}

void generate_rows(SimdLevel level, const Work& work, std::int64_t b, std::int64_t e,
                   const SlabRows<Word>& bits, const SlabRows<Index>& firsts, MatrixX3d& V,
                   MatrixX3i& F, Word* masks) {
  if (level == SimdLevel::kDefault) {
    return generate_rows_generic(work, b, e, bits, firsts, V, F, masks);
  }
  generate_rows_bits(work, b, e, bits, firsts, V, F, masks);
}

std::string size_string(const ScalarGridView& g) {
  return std::to_string(g.nx) + "x" + std::to_string(g.ny) + "x" + std::to_string(g.nz);
}

[[noreturn]] void throw_non_finite(const ScalarGridView& g) {
  for (Index i = 0; i < g.nx; ++i) {
    for (Index j = 0; j < g.ny; ++j) {
      for (Index k = 0; k < g.nz; ++k) {
        const float x = g.at(i, j, k);
        if (!std::isfinite(x)) {
          std::ostringstream s;
          s << "marching_cubes: grid value [" << i << ", " << j << ", " << k << "] of the "
            << size_string(g) << " grid is " << x << "; expected a finite float";
          throw InputError(s.str());
        }
      }
    }
  }
  throw InputError("marching_cubes: grid holds a non-finite value");
}

TriMesh extract(const ScalarGridView& g, float iso, int threads, SimdLevel level) {
  TriMesh mesh;
  if (g.nx < 2 || g.ny < 2 || g.nz < 2) {
    mesh.V.resize(0, 3);
    mesh.F.resize(0, 3);
    return mesh;
  }
  marching_cubes_table();  // generated here, outside parallel code, on first use
  Work work{g, iso, make_layout(g), {}, {}};
  const Layout& L = work.L;
  const int W = L.words;
  std::vector<Word> bits(static_cast<std::size_t>(L.rows) * W);
  work.counts.resize(static_cast<std::size_t>(L.rows) * kCounts);
  work.first.resize(static_cast<std::size_t>(L.rows) * kCounts);
  // Fixed contiguous slabs of rows, so the scan does not depend on how OpenMP schedules.
  const std::int64_t max_chunks =
      std::min<std::int64_t>(L.nx, g.num_values() / kMinSamplesPerChunk);
  const int chunks =
      static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(threads, max_chunks)));
  auto chunk_begin = [&](int c) {
    return L.rows * c / chunks;
  };
  auto halo_end = [&](int c) {
    return std::min<std::int64_t>(L.rows, chunk_begin(c + 1) + L.ny + 1);
  };
  std::vector<std::array<std::int64_t, 2>> chunk_total(chunks + 1, {0, 0});
  bool finite = true;

  // (1) classify: sign bits of the slab's samples (and of its halo rows); (2) count crossed
  // edges and triangles per row.
#pragma omp parallel for schedule(static) num_threads(chunks) reduction(&& : finite)
  for (int c = 0; c < chunks; ++c) {
    const std::int64_t b = chunk_begin(c), e = chunk_begin(c + 1), he = halo_end(c);
    std::vector<Word> halo(static_cast<std::size_t>(he - e) * W);
    finite = classify_rows(level, g.values, b, e, L.nz, iso, &bits[b * W], W) && finite;
    classify_rows(level, g.values, e, he, L.nz, iso, halo.data(), W);
    count_rows(level, work, b, e, SlabRows<Word>{bits.data(), e, halo.data(), W});
    std::array<std::int64_t, 2> total{0, 0};
    for (std::int64_t r = b; r < e; ++r) {
      const Index* n = &work.counts[r * kCounts];
      total[0] += std::int64_t{n[0]} + n[1] + n[2];
      total[1] += n[3];
    }
    chunk_total[c + 1] = total;
  }
  if (!finite) throw_non_finite(g);

  // (3) exclusive scan: serial over slabs, then within each slab (and its halo) in parallel.
  for (int c = 0; c < chunks; ++c) {
    chunk_total[c + 1][0] += chunk_total[c][0];
    chunk_total[c + 1][1] += chunk_total[c][1];
  }
  const std::int64_t num_vertices = chunk_total[chunks][0];
  const std::int64_t num_triangles = chunk_total[chunks][1];
  constexpr std::int64_t kMaxIndex = std::numeric_limits<Index>::max();
  if (num_vertices > kMaxIndex || num_triangles > kMaxIndex) {
    throw InputError("marching_cubes: the surface of this " + size_string(g) + " grid has " +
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
      Index* first = r < e ? &work.first[r * kCounts] : &halo[(r - e) * kCounts];
      const Index* n = &work.counts[r * kCounts];
      for (int a = 0; a < 3; ++a) {
        first[a] = static_cast<Index>(v);
        v += n[a];
      }
      first[3] = static_cast<Index>(t);
      t += n[3];
    }
    std::vector<Word> masks(static_cast<std::size_t>(16) * W);
    generate_rows(level, work, b, e, SlabRows<Word>{bits.data(), L.rows, nullptr, W},
                  SlabRows<Index>{work.first.data(), e, halo.data(), kCounts}, mesh.V, mesh.F,
                  masks.data());
  }
  return mesh;
}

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

SimdLevel checked_level(const MarchingCubesOptions& options) {
  if (options.simd > hardware_simd_level()) {
    throw InputError(std::string("marching_cubes: SIMD level ") + simd_level_name(options.simd) +
                     " requested, this CPU supports up to " +
                     simd_level_name(hardware_simd_level()));
  }
  return options.simd;
}

}  // namespace

TriMesh marching_cubes(const ScalarGridView& grid, float iso, const MarchingCubesOptions& options) {
  check_grid(grid, iso);
  return extract(grid, iso, resolve_threads(options), checked_level(options));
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
  const SimdLevel level = checked_level(options);
  const int n = static_cast<int>(grids.size());
  std::vector<TriMesh> meshes(grids.size());
  // Small grids: one grid per thread (row slabs of a small grid give little work per thread).
  const bool per_grid = threads > 1 && n >= 2 &&
                        std::all_of(grids.begin(), grids.end(),
                                    [](const auto& g) { return g.num_values() <= kSmallGrid; });
  if (!per_grid) {
    for (int s = 0; s < n; ++s) {
      try {
        meshes[s] = extract(grids[s], iso, threads, level);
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
      meshes[s] = extract(grids[s], iso, 1, level);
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
