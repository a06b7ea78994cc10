#pragma once
// A fused CPU forward of the implicit decoder g(x, z) for one code, for meshing (issue 18:
// meshing a code at 128^3 is ~10^5 decoder evaluations; LibTorch's per-layer GEMM and Softplus
// ran ~25k points/s on one core). The code's contribution to the first layer and to the skip
// layer is folded into their biases once per code, so the first layer is a 3-input affine map;
// each block of 16 or 32 points then runs every layer with the points across vector lanes
// (channel-major in a per-thread buffer that stays in L1), four output channels per pass over the
// inputs, and Softplus(beta) as max(x, 0) + log1p(exp(-beta |x|)) / beta with polynomial exp and
// log1p (relative error ~1e-7). No LibTorch here: learn/implicit/implicit_decoder.h packs a
// decoder (pack_decoder) and tests compare against its forward.

#include <cstdint>
#include <vector>

#include "geometry/core/simd_level.h"

namespace arapd::learn {

// The decoder's layers for one code z, row-major [out][in] (learn/implicit/implicit_decoder.h).
struct PackedDecoder {
  int width = 0, layers = 0, skip = 0;  // as ImplicitDecoderOptions
  double beta = 100.0;                  // Softplus beta
  // Layer 0: pre = first_x (width x 3) x + first_bias, with the code and the centre folded in.
  std::vector<float> first_x, first_bias;
  // Layers 1 .. layers-1: pre = weight[l] (width x width) h + bias[l]; the skip layer adds
  // skip_x (width x 3) x (its bias holds the code's part, the 1/sqrt(2) is in its weights).
  std::vector<std::vector<float>> weight, bias;
  std::vector<float> skip_x;
  std::vector<float> out_weight;  // width
  float out_bias = 0;
};

// g at n points (row-major n x 3 doubles, row stride `stride` >= 3) into values (n). Parallel
// over point blocks (OpenMP, `threads` of them; 0 = omp_get_max_threads()) when n is large;
// results do not depend on the thread count.
void implicit_decoder_forward(const PackedDecoder& decoder, const double* points, std::int64_t n,
                              std::int64_t stride, float* values,
                              geometry::SimdLevel simd = geometry::best_simd_level(),
                              int threads = 0);

}  // namespace arapd::learn
