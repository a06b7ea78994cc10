#version 450
// Marching cubes, first pass (the others and the item numbering: shaders/marching_cubes.comp):
// mask[item] bit b = sample (i, j, 32 s + b) of the item's grid is inside (value < iso), bits
// past nz cleared. A shader of its own because llvmpipe runs both sides of every branch, so a
// pass costs as much as all the code in its shader; this one is the only full read of the values.
// The host pads every row to whole 32-sample segments (mc_padded_values in
// gpu/vulkan_backend.cpp), so a segment is 8 aligned rgba32f texels: on llvmpipe every buffer
// read is a loop over the lanes, and a texel fetch of 4 samples costs about what a storage load
// of one did (the pass ran ~5x faster at 128^3 than with 32 float loads).
// Workgroups serve grids as in marching_cubes.comp (push constants and grid table alike).

layout(local_size_x = 256) in;

layout(set = 0, binding = 0) uniform samplerBuffer values;  // all grids, padded rows, rgba32f
layout(std430, set = 0, binding = 1) buffer Work {
  uint work[];
};  // as in marching_cubes.comp

// The push-constant block of marching_cubes.comp (MarchingCubesPush in gpu/vulkan_backend.cpp).
layout(push_constant) uniform Push {
  uint mode;             // unused here
  uint num_grids;        // entries of the grid table
  uint groups_per_grid;  // workgroups serving each grid
  uint pad0;
  float iso;
  uint mask_base;      // work word of mask[0]
  uint tri_scan_base;  // unused here
  uint pad1;
}
pc;

const uint kGridBase = 512u;  // the grid table, 8 words per grid (McGrid)

void main() {
  uint gb = kGridBase + 8u * (gl_WorkGroupID.x / pc.groups_per_grid);
  uint nz = work[gb + 2u], segs = work[gb + 3u];
  uint value_offset = work[gb + 4u], item_start = work[gb + 5u];
  uint items = work[gb] * work[gb + 1u] * segs;
  uint stride = pc.groups_per_grid * gl_WorkGroupSize.x;
  uint rel = (gl_WorkGroupID.x % pc.groups_per_grid) * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  // Item rel = r * segs + s starts at sample 32 rel of its grid (rows padded); s is kept by
  // additions along the stride.
  uint s = rel % segs, ds = stride % segs;
  for (; rel < items; rel += stride) {
    int t0 = int((value_offset + 32u * rel) / 4u);
    uint m = 0u;
    for (int q = 0; q < 8; ++q) {
      bvec4 in4 = lessThan(texelFetch(values, t0 + q), vec4(pc.iso));
      m |= (uint(in4.x) | uint(in4.y) << 1 | uint(in4.z) << 2 | uint(in4.w) << 3) << (4 * q);
    }
    uint len = nz - 32u * s;
    work[pc.mask_base + item_start + rel] = len >= 32u ? m : m & ((1u << len) - 1u);
    s += ds;
    s = s >= segs ? s - segs : s;
  }
}
