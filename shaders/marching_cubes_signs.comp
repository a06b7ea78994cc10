#version 450
// Marching cubes, first pass (the others and the item numbering: shaders/marching_cubes.comp):
// mask[item] bit b = sample (i, j, 32 s + b) of the item's grid is inside (value < iso), bits
// past nz cleared; and the grid's non-finite flag set where any of its samples is NaN or +-inf
// (the host then finds the first one for the error message). A shader of its own because
// llvmpipe runs both sides of every branch, so a pass costs as much as all the code in its
// shader; this one is the only full read of the values.
// Rows are 4-sample aligned (row stride nz rounded up to 4, mc_row_stride in
// gpu/vulkan/marching_cubes_op.cpp: the caller's own array where nz % 4 == 0), so a segment is 8 rgba32f
// texels: on llvmpipe every buffer read is a loop over the lanes, and a texel fetch of 4 samples
// costs about what a storage load of one did (the pass ran ~5x faster at 128^3 than with 32
// float loads). The last segment of a row reads on into the next row (masked off), the last
// row's up to the values' last texel (clamped).
// Workgroups serve grids as in marching_cubes.comp (push constants and grid table alike).

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_vote : require

layout(local_size_x = 256) in;

layout(set = 0, binding = 0) uniform samplerBuffer values;  // all grids, rgba32f
layout(std430, set = 0, binding = 1) buffer Work {
  uint work[];
};  // as in marching_cubes.comp

// The push-constant block of marching_cubes.comp (MarchingCubesPush in gpu/vulkan/marching_cubes_op.cpp).
layout(push_constant) uniform Push {
  uint mode;             // unused here
  uint num_grids;        // entries of the grid table
  uint groups_per_grid;  // workgroups serving each grid
  uint pad0;
  float iso;
  uint mask_base;  // work word of mask[0]
  uint pad1;
  uint pad2;
  uint active_counts;  // work word of the active-item counters; the non-finite flags follow
  uint last_texel;     // the last texel of `values`
  uint pad3;
  uint pad4;
}
pc;

const uint kGridBase = 512u;  // the grid table, 8 words per grid (McGrid)

void main() {
  uint g = gl_WorkGroupID.x / pc.groups_per_grid;
  uint gb = kGridBase + 8u * g;
  uint ny = work[gb + 1u], nz = work[gb + 2u], segs = work[gb + 3u];
  uint value_offset = work[gb + 4u], item_start = work[gb + 5u];
  uint items = work[gb] * ny * segs;
  uint pz = (nz + 3u) & ~3u;  // the row stride
  uint stride = pc.groups_per_grid * gl_WorkGroupSize.x;
  uint rel = (gl_WorkGroupID.x % pc.groups_per_grid) * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  // Item rel = r * segs + s starts at sample r * pz + 32 s of its grid; (r, s) kept by additions
  // along the stride.
  uint r = rel / segs, s = rel - r * segs;
  uint dr = stride / segs, ds = stride - dr * segs;
  bool finite = true;
  for (; rel < items; rel += stride) {
    uint t0 = (value_offset + r * pz + 32u * s) / 4u;
    uint len = nz - 32u * s;  // samples of the row in this segment (> 0)
    uint m = 0u;
    for (uint q = 0u; q < 8u; ++q) {
      vec4 v = texelFetch(values, int(min(t0 + q, pc.last_texel)));
      bvec4 mine = lessThan(uvec4(4u * q) + uvec4(0u, 1u, 2u, 3u), uvec4(len));
      bvec4 bad = bvec4(uvec4(isnan(v)) | uvec4(isinf(v)));
      finite = finite && !any(bvec4(uvec4(bad) & uvec4(mine)));
      bvec4 in4 = lessThan(v, vec4(pc.iso));
      m |= (uint(in4.x) | uint(in4.y) << 1 | uint(in4.z) << 2 | uint(in4.w) << 3) << (4u * q);
    }
    work[pc.mask_base + item_start + rel] = len >= 32u ? m : m & ((1u << len) - 1u);
    s += ds;
    r += dr;
    if (s >= segs) {
      s -= segs;
      ++r;
    }
  }
  // One flag write per subgroup that saw a non-finite sample of the grid (samples past a row's
  // end are not counted: they belong to the next row, or grid, or are padding).
  if (subgroupAny(!finite) && subgroupElect()) {
    atomicOr(work[pc.active_counts + pc.num_grids + g], 1u);
  }
}
