#version 450
// Per-row nearest-rank percentile (the p_c-th percentile of the residuals r_i in r_deform, paper
// section "Stage III"); the CPU reference and the exact definition are in geometry/percentile.h.
// The host computes the 0-based rank k - 1 exactly as geometry/percentile.cpp does, so this
// kernel only selects the (rank + 1)-th smallest value of each row; the result is bit-identical
// to the CPU one (an element of the row, or the canonical quiet NaN when it lands in the NaN
// tail).
//
// One workgroup of 256 invocations per row. Radix select on order-preserving uint32 keys (-inf <
// finite < +inf < NaN, -0 before +0), as the CPU reference does it: first the key range [lo, hi]
// of the row (per-invocation min/max, then one shared atomic each), which answers p = 0 and
// p = 100 at once; then passes over the 8 leading bits of (key - lo) within the range still
// open, each a shared-memory histogram (atomics) + a 256-bucket scan that keeps the bucket
// holding the rank, until the range is a single key (at most 4 passes). Once the surviving
// candidates fit in shared memory (kCap) they are gathered there, so later passes do not
// re-read the row. Row length is bounded only by the binding (maxStorageBufferRange).
// No subgroup operations, so nothing depends on the subgroup size (8 on lavapipe).

layout(local_size_x = 256) in;

// Floats as raw bits: reading them as uint keeps NaN payloads and -0 exactly.
layout(std430, set = 0, binding = 0) readonly buffer Values { uint values[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Result { uint result[]; };

// Mirrored on the host by PercentilePush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint cols;  // values per row (>= 1)
  uint rank;  // 0-based rank to select, < cols
  uint rows;  // rows in this dispatch (one workgroup each)
  uint pad;
} pc;

const uint kGroup = 256u;
const uint kCap = 2048u;           // candidates gathered in shared memory (8 KiB)
const uint kNanKey = 0xffffffffu;  // every NaN, after +inf (0xff800000)

shared uint hist[256];
shared uint cand[kCap];
shared uint s_lo;
shared uint s_hi;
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

void main() {
  const uint row = gl_WorkGroupID.x;
  if (row >= pc.rows) return;  // uniform over the workgroup
  const uint tid = gl_LocalInvocationID.x;
  const uint base = row * pc.cols;

  // Key range of the row.
  uint lo = 0xffffffffu;
  uint hi = 0u;
  for (uint i = tid; i < pc.cols; i += kGroup) {
    const uint key = key_of(values[base + i]);
    lo = min(lo, key);
    hi = max(hi, key);
  }
  if (tid == 0u) {
    s_lo = 0xffffffffu;
    s_hi = 0u;
  }
  barrier();
  atomicMin(s_lo, lo);
  atomicMax(s_hi, hi);
  barrier();
  lo = s_lo;
  hi = s_hi;

  uint rank = pc.rank;
  if (rank == 0u) hi = lo;
  if (rank == pc.cols - 1u) lo = hi;
  // Open range: the answer is a key in [lo, lo + range], rank counted from lo. Every value below
  // is the same in all invocations, so the loop and its barriers are uniform.
  uint range = hi - lo;
  bool cached = false;  // candidates are cand[0, n) instead of the row
  uint n = 0u;
  while (range != 0u) {
    const uint shift = uint(max(findMSB(range) - 7, 0));  // (range >> shift) < 256
    hist[tid] = 0u;
    barrier();
    if (cached) {
      for (uint i = tid; i < n; i += kGroup) {
        const uint d = cand[i] - lo;
        if (d <= range) atomicAdd(hist[d >> shift], 1u);
      }
    } else {
      for (uint i = tid; i < pc.cols; i += kGroup) {
        const uint d = key_of(values[base + i]) - lo;  // keys below lo wrap above range
        if (d <= range) atomicAdd(hist[d >> shift], 1u);
      }
    }
    barrier();
    // Inclusive Hillis-Steele scan of the 256 bucket counts.
    for (uint offset = 1u; offset < kGroup; offset <<= 1u) {
      const uint add = tid >= offset ? hist[tid - offset] : 0u;
      barrier();
      hist[tid] += add;
      barrier();
    }
    const uint inclusive = hist[tid];
    const uint exclusive = tid == 0u ? 0u : hist[tid - 1u];
    if (exclusive <= rank && rank < inclusive) {  // exactly one bucket holds the rank
      s_digit = tid;
      s_rank = rank - exclusive;
      s_count = inclusive - exclusive;
    }
    barrier();
    const uint first = s_digit << shift;  // <= range
    const uint count = s_count;
    rank = s_rank;
    lo += first;
    range = shift == 0u ? 0u : min(range - first, (1u << shift) - 1u);
    if (!cached && range != 0u && count <= kCap) {
      if (tid == 0u) s_fill = 0u;
      barrier();
      for (uint i = tid; i < pc.cols; i += kGroup) {
        const uint key = key_of(values[base + i]);
        if (key - lo <= range) {
          const uint slot = atomicAdd(s_fill, 1u);  // < count <= kCap; guarded all the same
          if (slot < kCap) cand[slot] = key;
        }
      }
      cached = true;
      n = count;
    }
    barrier();  // hist, cand and s_* are complete / read before the next pass rewrites them
  }
  if (tid == 0u) result[row] = value_of(lo);
}
