#pragma once
// The instruction set the SIMD kernels dispatch to (svd3x3, fit_rotations, chamfer_hausdorff,
// marching_cubes, the fused Chebyshev kernels of learn/mesh): the best this CPU runs, capped by the
// environment variable ARAPD_ISA = generic | avx2 | avx512, so that every path can be measured and
// tested on any machine (an AVX-512 CPU runs the AVX2 and baseline paths too). A cap above the
// CPU's level changes nothing; an unknown value is an InputError at the first dispatch.

#include <string>

namespace arapd::geometry {

// All levels run the same algorithms; results agree to a few float32 ulps (FMA contraction
// differs), within each kernel's stated accuracy.
enum class SimdLevel {
  kDefault,  // baseline x86-64 (SSE2): "generic"
  kAvx2,     // AVX2 + FMA (+ POPCNT, BMI1/2): "avx2"
  kAvx512,   // AVX-512 F/DQ/VL/BW + FMA (+ POPCNT, BMI1/2): "avx512"
};

// The highest level this CPU runs (checked once).
SimdLevel hardware_simd_level();

// The level the kernels use: hardware_simd_level() capped by ARAPD_ISA (read once).
SimdLevel best_simd_level();

// "generic", "avx2", "avx512".
const char* simd_level_name(SimdLevel level);

// The CPU model (/proc/cpuinfo "model name"; "unknown CPU" where it cannot be read) and the
// dispatch, for benchmark headers: "AMD EPYC; ISA path avx2 (CPU avx512, ARAPD_ISA=avx2)".
std::string cpu_and_simd_description();

}  // namespace arapd::geometry
