#version 450
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
// The exact slow path of shaders/percentile.comp, as a dispatch of its own: one workgroup per
// row that the sample-bracketed kernel flagged (its window missed the rank or overflowed; the
// host lists those rows in `fallback_rows`), each selecting the key of rank `rank` of its row by
// radix select. Split out because lavapipe runs both sides of every branch: inside
// percentile.comp this path cost every row 8-10 ms per call even though it is never taken on
// typical data (docs/benchmarks.md). Keys, ranks and the result are exactly those of
// percentile.comp (see there and geometry/kernels/percentile.h).

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Words {
  uint words[];
};
layout(std430, set = 0, binding = 1) writeonly buffer Result {
  uint result[];
};
layout(std430, set = 0, binding = 2) readonly buffer Rows {
  uint fallback_rows[];
};

// Mirrored on the host by PercentilePush in gpu/vulkan/percentile_op.cpp (as for percentile.comp,
// except that `rows` counts the entries of fallback_rows).
layout(push_constant) uniform Push {
  uint cols;   // values per row (>= 1)
  uint rank;   // 0-based rank to select, < cols
  uint rows;   // flagged rows in this dispatch (one workgroup each)
  uint first;  // words before the first row in binding 0 (the host aligns the binding)
}
pc;

const uint kGroup = 64u;  // = local_size_x
const uint kCap = 48u;    // as percentile.comp: candidates cached per invocation
const uint kNanKey = 0xffffffffu;

shared uint cand[kGroup * kCap];
shared uvec4 part[2][kGroup];
shared uint hist[256];
shared uint s_digit;
shared uint s_rank;
shared uint s_count;
shared uint s_fill;

uint key_of(uint u) {
  if ((u & 0x7fffffffu) > 0x7f800000u) return kNanKey;
  return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

uint value_of(uint key) {
  if (key > 0xff800000u) return 0x7fc00000u;  // std::numeric_limits<float>::quiet_NaN()
  return (key & 0x80000000u) != 0u ? (key ^ 0x80000000u) : ~key;
}

uint word_at(uint i) {
  return words[i];
}

uvec2 workgroup_min_max(uvec2 v, inout uint parity) {
  const uvec2 s = uvec2(subgroupMin(v.x), subgroupMax(v.y));
  if (subgroupElect()) part[parity][gl_SubgroupID].xy = s;
  barrier();
  uvec2 m = uvec2(0xffffffffu, 0u);
  for (uint j = gl_SubgroupInvocationID; j < gl_NumSubgroups; j += gl_SubgroupSize) {
    const uvec2 o = part[parity][j].xy;
    m = uvec2(min(m.x, o.x), max(m.y, o.y));
  }
  parity ^= 1u;
  return uvec2(subgroupMin(m.x), subgroupMax(m.y));
}

// Exact radix select of the row's key of rank `rank`: the key range [lo, hi] of the row, then
// passes over the 8 leading bits of (key - lo) within the range still open, each a shared-memory
// histogram (atomics) whose scan keeps the bucket holding the rank, until the range is a single
// key; the surviving candidates are gathered into shared memory once they fit, so later passes
// do not re-read the row.
uint radix_select(uint base, uint rank, inout uint parity) {
  const uint tid = gl_LocalInvocationID.x;
  uvec2 m = uvec2(0xffffffffu, 0u);
  for (uint i = tid; i < pc.cols; i += kGroup) {
    const uint key = key_of(word_at(base + i));
    m = uvec2(min(m.x, key), max(m.y, key));
  }
  m = workgroup_min_max(m, parity);
  uint lo = m.x;
  const uint hi = m.y;
  // Open range: the answer is a key in [lo, lo + range], rank counted from lo. Every value below
  // is the same in all invocations, so the loop and its barriers are uniform.
  uint range = hi - lo;
  bool cached = false;  // candidates are cand[0, n) instead of the row
  uint n = 0u;
  const uint cap = kGroup * kCap;
  while (range != 0u) {
    const uint shift = uint(max(findMSB(range) - 7, 0));  // (range >> shift) < 256
    for (uint b = tid; b < 256u; b += kGroup) hist[b] = 0u;
    barrier();
    if (cached) {
      for (uint i = tid; i < n; i += kGroup) {
        const uint d = cand[i] - lo;
        if (d <= range) atomicAdd(hist[d >> shift], 1u);
      }
    } else {
      for (uint i = tid; i < pc.cols; i += kGroup) {
        const uint d = key_of(word_at(base + i)) - lo;  // keys below lo wrap above range
        if (d <= range) atomicAdd(hist[d >> shift], 1u);
      }
    }
    barrier();
    if (tid == 0u) {  // serial scan of the 256 bucket counts: this is the rare path
      uint cum = 0u;
      for (uint b = 0u; b < 256u; ++b) {
        const uint next = cum + hist[b];
        if (cum <= rank && rank < next) {
          s_digit = b;
          s_rank = rank - cum;
          s_count = next - cum;
        }
        cum = next;
      }
    }
    barrier();
    const uint first = s_digit << shift;  // <= range
    const uint count = s_count;
    rank = s_rank;
    lo += first;
    range = shift == 0u ? 0u : min(range - first, (1u << shift) - 1u);
    if (!cached && range != 0u && count <= cap) {
      if (tid == 0u) s_fill = 0u;
      barrier();
      for (uint i = tid; i < pc.cols; i += kGroup) {
        const uint key = key_of(word_at(base + i));
        if (key - lo <= range) {
          const uint slot = atomicAdd(s_fill, 1u);  // < count <= cap; guarded all the same
          if (slot < cap) cand[slot] = key;
        }
      }
      cached = true;
      n = count;
    }
    barrier();  // hist, cand and s_* are complete / read before the next pass rewrites them
  }
  return lo;
}

void main() {
  if (gl_WorkGroupID.x >= pc.rows) return;  // uniform over the workgroup
  const uint row = fallback_rows[gl_WorkGroupID.x];
  uint parity = 0u;
  const uint key = radix_select(pc.first + row * pc.cols, pc.rank, parity);
  if (gl_LocalInvocationID.x == 0u) result[row] = value_of(key);
}
