#version 450
// Marching cubes (CPU reference and the exact output definition: geometry/marching_cubes.h),
// one invocation per grid sample s = (i * ny + j) * nz + k, in two modes (push constant):
//   mode 0 (classify): for each axis a, flags[slot] = 1 when the grid edge {p, p + e_a} exists
//     (index_a + 1 < n_a) and its ends differ in sign (inside = value < iso), with
//     slot = ((i * ny + j) * 3 + a) * nz + k; and flags[3N + s] = triangle count of cube s from
//     the case table (0 where the cube would leave the grid).
//   mode 1 (generate), after the host has replaced both arrays by their exclusive prefix scans:
//     each crossed edge writes (slot, t) at its scanned vertex index, t = (iso - v0) / (v1 - v0)
//     in float32 (exactly 0 or 1 where an end equals iso); each cube writes its triangles at its
//     scanned offset, in table order, each cube edge mapped to its global slot's vertex index.
// The host maps (slot, t) to p + t e_a through the box in double, so positions differ from the
// CPU (t in double) only by the float32 rounding of t: |dV| <= ~1e-6 spacing for ordinary data.
// The case table (geometry/marching_cubes_table.h) is uploaded as plain uint data, not retyped.

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Values { float values[]; };
// [0, 256) num_triangles; [256, 256 + 256 * 15) triangle edges; then 12 entries of
// kCubeEdgeCorner[e][0].
layout(std430, set = 0, binding = 1) readonly buffer Table { uint table[]; };
// [0, 3N) edge-slot flags (mode 0) / vertex indices (mode 1); [3N, 4N) cube triangle counts /
// first triangle indices.
layout(std430, set = 0, binding = 2) buffer Counts { uint counts[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Verts { uint verts[]; };  // (slot, t bits)
layout(std430, set = 0, binding = 4) writeonly buffer Tris { uint tris[]; };    // 3 per triangle

// Mirrored on the host by MarchingCubesPush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint nx;
  uint ny;
  uint nz;
  uint mode;   // 0 classify, 1 generate
  float iso;
  uint first;  // first sample of this dispatch
  uint count;  // samples in this dispatch
  uint pad;
} pc;

const uint kEdgeBase = 256u;
const uint kCornerBase = 256u + 256u * 15u;

bool inside(uint s) { return values[s] < pc.iso; }

uint cube_case(uint i, uint j, uint k) {
  uint code = 0u;
  for (uint c = 0u; c < 8u; ++c) {
    uint s = ((i + (c & 1u)) * pc.ny + j + ((c >> 1) & 1u)) * pc.nz + k + ((c >> 2) & 1u);
    if (inside(s)) code |= 1u << c;
  }
  return code;
}

void main() {
  uint local = gl_GlobalInvocationID.x;
  if (local >= pc.count) return;
  uint s = pc.first + local;
  uint N = pc.nx * pc.ny * pc.nz;
  uint k = s % pc.nz;
  uint r = s / pc.nz;
  uint j = r % pc.ny;
  uint i = r / pc.ny;
  uint next[3] = uint[3](pc.ny * pc.nz, pc.nz, 1u);
  bool has[3] = bool[3](i + 1u < pc.nx, j + 1u < pc.ny, k + 1u < pc.nz);
  bool in0 = inside(s);
  bool cube = has[0] && has[1] && has[2];
  if (pc.mode == 0u) {
    for (uint a = 0u; a < 3u; ++a) {
      uint slot = (r * 3u + a) * pc.nz + k;
      counts[slot] = (has[a] && in0 != inside(s + next[a])) ? 1u : 0u;
    }
    counts[3u * N + s] = cube ? table[cube_case(i, j, k)] : 0u;
    return;
  }
  for (uint a = 0u; a < 3u; ++a) {
    if (!has[a] || in0 == inside(s + next[a])) continue;
    uint slot = (r * 3u + a) * pc.nz + k;
    uint v = counts[slot];
    float v0 = values[s], v1 = values[s + next[a]];
    float t = (pc.iso - v0) / (v1 - v0);
    verts[2u * v] = slot;
    verts[2u * v + 1u] = floatBitsToUint(t);
  }
  if (!cube) return;
  uint code = cube_case(i, j, k);
  uint nt = table[code];
  uint out_t = counts[3u * N + s];
  for (uint t = 0u; t < nt; ++t) {
    for (uint c = 0u; c < 3u; ++c) {
      uint e = table[kEdgeBase + code * 15u + 3u * t + c];
      uint c0 = table[kCornerBase + e];
      uint a = e / 4u;
      uint slot = (((i + (c0 & 1u)) * pc.ny + j + ((c0 >> 1) & 1u)) * 3u + a) * pc.nz + k +
                  ((c0 >> 2) & 1u);
      tris[3u * (out_t + t) + c] = counts[slot];
    }
  }
}
