#version 450
// Exclusive prefix sum (uint, wrapping) of n words of a storage buffer, in place: reduce-then-scan
// (Merrill & Garland 2016, "Single-pass Parallel Prefix Scan with Decoupled Look-back", section
// 3.2, without the look-back), work-efficient, in two dispatches of the same workgroup count W.
// Workgroup w owns the words [w * chunk, (w + 1) * chunk) (chunk a multiple of kTile):
//   mode 0 (reduce): sums[w] = the sum of its words.
//   mode 1 (scan): carry = sums[0] + ... + sums[w - 1] (every workgroup reduces the <= W sums
//     itself, so there is no third pass for the top level); then tile by tile, each tile's words
//     become carry + their exclusive scan within the tile, and carry grows by the tile's total.
// The host records mode 0, a barrier, mode 1 (used by marching cubes, gpu/vulkan_backend.cpp).
// Within a tile each invocation owns kPerThread consecutive words; subgroup adds (basic +
// arithmetic) combine a subgroup's invocations, shared memory the subgroups, for any subgroup
// size (8 on lavapipe).
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

layout(local_size_x = 256) in;

layout(std430, set = 0, binding = 0) buffer Data { uint data[]; };

// Mirrored on the host by ScanPush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint mode;         // 0 reduce, 1 scan
  uint n;            // words to scan
  uint offset;       // data word of the first one
  uint sums_offset;  // data word of sums[0] (W words)
  uint chunk;        // words per workgroup, a multiple of kTile
  uint pad0;
  uint pad1;
  uint pad2;
} pc;

const uint kPerThread = 16u;
const uint kTile = 256u * kPerThread;  // words per workgroup and step

// Per subgroup, then the workgroup total at [256]; two copies used alternately, so one call's
// reads never race with the next call's writes (two barriers apart).
shared uint partial[2][257];

// Exclusive scan of x over the workgroup's invocations (in invocation order; gl_SubgroupID
// orders the subgroups, gl_SubgroupInvocationID the invocations within one); total = the sum.
// Must be reached by the whole workgroup (barriers).
uint workgroup_scan(uint x, uint copy, out uint total) {
  uint before = subgroupExclusiveAdd(x);
  uint sum = subgroupAdd(x);
  if (subgroupElect()) partial[copy][gl_SubgroupID] = sum;
  barrier();
  if (gl_SubgroupID == 0u) {  // the subgroup sums, gl_SubgroupSize at a time
    uint carry = 0u;
    for (uint base = 0u; base < gl_NumSubgroups; base += gl_SubgroupSize) {
      uint idx = base + gl_SubgroupInvocationID;
      uint v = idx < gl_NumSubgroups ? partial[copy][idx] : 0u;
      uint ex = subgroupExclusiveAdd(v);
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
  uint total;

  if (pc.mode == 0u) {
    uint own = 0u;
    for (uint x = begin + lid; x < end; x += 256u) own += data[pc.offset + x];
    workgroup_scan(own, 0u, total);
    if (lid == 0u) data[pc.sums_offset + w] = total;
    return;
  }

  uint own = 0u;
  for (uint x = lid; x < w; x += 256u) own += data[pc.sums_offset + x];
  workgroup_scan(own, 0u, total);
  uint carry = total;
  uint copy = 1u;
  for (uint tile = begin; tile < end; tile += kTile) {
    uint first = tile + lid * kPerThread;
    uint last = min(first + kPerThread, end);
    uint v[kPerThread];
    own = 0u;
    for (uint e = 0u; e < kPerThread; ++e) {
      v[e] = first + e < last ? data[pc.offset + first + e] : 0u;
      own += v[e];
    }
    uint acc = carry + workgroup_scan(own, copy, total);
    for (uint e = 0u; e < kPerThread; ++e) {
      if (first + e < last) data[pc.offset + first + e] = acc;
      acc += v[e];
    }
    carry += total;
    copy ^= 1u;
  }
}
