#version 450
// Exclusive prefix sums (uint, wrapping) of the x and the y components of n uvec4 records of a
// storage buffer, in place, z and w left as they are (marching cubes' row records: x the row's
// vertex count, y its triangle count, z and w per-axis counts that only the row needs; see
// shaders/marching_cubes.comp). Reduce-then-scan (Merrill & Garland 2016, "Single-pass Parallel
// Prefix Scan with Decoupled Look-back", section 3.2, without the look-back), work-efficient, in
// two dispatches of the same workgroup count W. Workgroup w owns the records
// [w * chunk, (w + 1) * chunk) (chunk a multiple of kTile):
//   mode 0 (reduce): sums[w] = the sums of its records' x and y.
//   mode 1 (scan): carry = sums[0] + ... + sums[w - 1] (every workgroup reduces the <= W sums
//     itself, so there is no third pass for the top level); then tile by tile, each tile's
//     records get carry + their exclusive scan within the tile, and carry grows by the tile's
//     total.
// The host records mode 0, a barrier, mode 1 (gpu/vulkan/scan_op.cpp). Within a tile each
// invocation owns kPerThread consecutive records, read as rgba32ui texels (on llvmpipe every
// buffer access is a loop over the lanes, and a texel fetch costs less than a storage load);
// subgroup adds (basic + arithmetic) combine a subgroup's invocations, shared memory the
// subgroups, for any subgroup size (8 on lavapipe).
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

layout(local_size_x = 256) in;

layout(std430, set = 0, binding = 0) buffer Data {
  uvec4 data[];
};
// The same buffer, read as rgba32ui texels (texel t = data[t]).
layout(set = 0, binding = 1) uniform usamplerBuffer data_ro;

// Mirrored on the host by ScanPush in gpu/vulkan/scan_op.cpp.
layout(push_constant) uniform Push {
  uint mode;         // 0 reduce, 1 scan
  uint n;            // records to scan
  uint offset;       // data index (uvec4) of the first one
  uint sums_offset;  // data index of sums[0] (W records, x and y used)
  uint chunk;        // records per workgroup, a multiple of kTile
  uint pad0;
  uint pad1;
  uint pad2;
}
pc;

const uint kPerThread = 4u;
const uint kTile = 256u * kPerThread;  // records per workgroup and step

// Per subgroup, then the workgroup total at [256]; two copies used alternately, so one call's
// reads never race with the next call's writes (two barriers apart).
shared uvec2 partial[2][257];

// Exclusive scan of x over the workgroup's invocations (in invocation order; gl_SubgroupID
// orders the subgroups, gl_SubgroupInvocationID the invocations within one); total = the sum.
// Must be reached by the whole workgroup (barriers).
uvec2 workgroup_scan(uvec2 x, uint copy, out uvec2 total) {
  uvec2 before = subgroupExclusiveAdd(x);
  uvec2 sum = subgroupAdd(x);
  if (subgroupElect()) partial[copy][gl_SubgroupID] = sum;
  barrier();
  if (gl_SubgroupID == 0u) {  // the subgroup sums, gl_SubgroupSize at a time
    uvec2 carry = uvec2(0u);
    for (uint base = 0u; base < gl_NumSubgroups; base += gl_SubgroupSize) {
      uint idx = base + gl_SubgroupInvocationID;
      uvec2 v = idx < gl_NumSubgroups ? partial[copy][idx] : uvec2(0u);
      uvec2 ex = subgroupExclusiveAdd(v);
      if (idx < gl_NumSubgroups) partial[copy][idx] = carry + ex;
      carry += subgroupAdd(v);
    }
    if (subgroupElect()) partial[copy][256] = carry;
  }
  barrier();
  total = partial[copy][256];
  return partial[copy][gl_SubgroupID] + before;
}

void main() {
  uint w = gl_WorkGroupID.x;
  uint lid = gl_LocalInvocationID.x;
  uint begin = w * pc.chunk;
  uint end = min(begin + pc.chunk, pc.n);
  uvec2 total;

  if (pc.mode == 0u) {
    uvec2 own = uvec2(0u);
    for (uint x = begin + lid; x < end; x += 256u)
      own += texelFetch(data_ro, int(pc.offset + x)).xy;
    workgroup_scan(own, 0u, total);
    if (lid == 0u) data[pc.sums_offset + w].xy = total;
    return;
  }

  uvec2 own = uvec2(0u);
  for (uint x = lid; x < w; x += 256u) own += texelFetch(data_ro, int(pc.sums_offset + x)).xy;
  workgroup_scan(own, 0u, total);
  uvec2 carry = total;
  uint copy = 1u;
  for (uint tile = begin; tile < end; tile += kTile) {
    uint first = tile + lid * kPerThread;
    uvec4 v[kPerThread];
    own = uvec2(0u);
    for (uint e = 0u; e < kPerThread; ++e) {
      v[e] = first + e < end ? texelFetch(data_ro, int(pc.offset + first + e)) : uvec4(0u);
      own += v[e].xy;
    }
    uvec2 acc = carry + workgroup_scan(own, copy, total);
    for (uint e = 0u; e < kPerThread; ++e) {
      uvec2 next = acc + v[e].xy;
      if (first + e < end) data[pc.offset + first + e] = uvec4(acc, v[e].zw);
      acc = next;
    }
    carry += total;
    copy ^= 1u;
  }
}
