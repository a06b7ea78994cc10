#version 450
// Marching cubes, first pass (the others and the item numbering: shaders/marching_cubes.comp):
// mask[item] bit b = sample (i, j, 32 s + b) of the item's grid is inside (value < iso), bits
// past nz cleared. A shader of its own because llvmpipe runs both sides of every branch, so a
// pass costs as much as all the code in its shader; this one is the only full read of the values.
// Workgroups serve grids as in marching_cubes.comp (push constants and grid table alike).

layout(local_size_x = 256) in;

layout(std430, set = 0, binding = 0) readonly buffer Values { float values[]; };  // all grids
layout(std430, set = 0, binding = 1) buffer Work { uint work[]; };  // as in marching_cubes.comp

// The push-constant block of marching_cubes.comp (MarchingCubesPush in gpu/vulkan_backend.cpp).
layout(push_constant) uniform Push {
  uint mode;             // unused here
  uint num_grids;        // entries of the grid table
  uint groups_per_grid;  // workgroups serving each grid
  uint pad0;
  float iso;
  uint mask_base;        // work word of mask[0]
  uint tri_scan_base;    // unused here
  uint pad1;
} pc;

const uint kGridBase = 512u;  // the grid table, 8 words per grid (McGrid)

void main() {
  uint gb = kGridBase + 8u * (gl_WorkGroupID.x / pc.groups_per_grid);
  uint nz = work[gb + 2u], segs = work[gb + 3u];
  uint value_offset = work[gb + 4u], item_start = work[gb + 5u];
  uint items = work[gb] * work[gb + 1u] * segs;
  uint stride = pc.groups_per_grid * gl_WorkGroupSize.x;
  uint rel = (gl_WorkGroupID.x % pc.groups_per_grid) * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  // Item rel = r * segs + s starts at value r * nz + 32 s; kept by additions along the stride.
  uint r = rel / segs, s = rel - r * segs;
  uint dr = stride / segs, ds = stride - dr * segs;
  for (; rel < items; rel += stride) {
    uint k0 = 32u * s;
    uint s0 = value_offset + r * nz + k0;
    // All 32 loads (a loop the compiler unrolls), the bits past the row's end cleared after:
    // the host pads the values buffer by 32 floats, so the last row's loads stay inside it.
    uint m = 0u;
    for (uint b = 0u; b < 32u; ++b) m |= uint(values[s0 + b] < pc.iso) << b;
    uint len = nz - k0;
    work[pc.mask_base + item_start + rel] = len >= 32u ? m : m & ((1u << len) - 1u);
    s += ds;
    r += dr;
    if (s >= segs) {
      s -= segs;
      ++r;
    }
  }
}
