#version 450
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
// Per-row nearest-rank percentile (the p_c-th percentile of the residuals r_i in r_deform, paper
// section "Stage III"); the CPU reference and the exact definition are in geometry/kernels/percentile.h.
// The host computes the 0-based rank k - 1 exactly as geometry/kernels/percentile.cpp does, so this
// kernel only selects the (rank + 1)-th smallest value of each row; the result is bit-identical
// to the CPU one (an element of the row, or the canonical quiet NaN when it lands in the NaN
// tail). Values are compared as order-preserving uint32 keys (-inf < finite < +inf < NaN, -0
// before +0), as the CPU reference does.
//
// One workgroup of kGroup invocations per row; sample-bracketed selection (the idea of Floyd and
// Rivest's SELECT: a sample brackets the rank, one pass over the row keeps only the bracket):
//  1. A strided sample of kSample keys (kPerLane per invocation, in registers). A few 8-bucket
//     steps over the sample's key range narrow [lo, hi] until it brackets the sample ranks
//     rank * kSample / cols -/+ 3 binomial standard deviations (+ 3), widened to whole buckets.
//  2. ONE pass over the row (four words a texel fetch): count the keys below lo, append the keys in
//     [lo, hi] to the invocation's own list in shared memory (kCap each: no atomics, no
//     cross-lane traffic), and count them in 8 buckets of [lo, hi] (the first step of 3.).
//  3. If the rank falls inside the window and no list overflowed, 8-bucket steps on the
//     candidates narrow it (each step drops the candidates outside the bucket kept by the step
//     before) until the bucket holding the rank is one key or holds at most kFinal candidates;
//     those are gathered into one shared array and ranked against each other in ONE step (each
//     of the first kRankers invocations counts the candidates below and equal to each of its
//     own: uniform loops, no reductions), which replaces the ~5 further steps and reductions that
//     narrowing the key range down to a single key took. Otherwise (an unrepresentative sample,
//     heavy ties at the rank) the row is flagged (kFallback) and the host runs the exact radix
//     select of shaders/percentile_fallback.comp over the flagged rows only, in a second dispatch:
//     correct for every input, just slower. It is a separate shader because lavapipe runs
//     both sides of every branch: inlined here, the never-taken path cost 8-10 ms per call.
// Rows of at most kDirect values skip the sample: the whole row is the window. The host may
// bind the caller's array itself (imported host memory), so a row starts at any word: `first`.
//
// Shaped by Mesa's lavapipe (llvmpipe), which runs a workgroup as 8-lane SIMD subgroups on one
// CPU thread and executes every shared-memory access and atomic lane by lane: shared atomics
// (the old kernel's first histogram), per-element shared stores and workgroup reductions are
// what costs there, row loads and register arithmetic are cheap (docs/benchmarks.md). Bucket
// counts are therefore packed 8-bit fields in registers, reduced once per step (subgroupAdd,
// one shared slot per subgroup, one barrier); the reductions after the pass and after each
// step are scans, so they also give each invocation its slots in the final array. lavapipe
// also runs both sides of every branch (masked) and every loop at least once, so a path costs
// whether taken or not: fewer loop trips, not skipped branches, save time there. Subgroup
// operations (basic, arithmetic) serve
// only for reductions; nothing depends on the subgroup size.

// 32 invocations a row, not 64: lavapipe pays per subgroup for every reduction, barrier and
// per-row step (bracketing, bucket picks), so fewer subgroups with more elements each cost
// ~19 % less CPU time per call (2000 x 6890, one thread: 64 -> 95 ms, 32 -> 77 ms, 16 -> 76 ms).
layout(local_size_x = 32) in;

// Floats as raw bits, four per texel (a rgba32ui view): reading them as uint keeps NaN payloads
// and -0 exactly. A texel fetch, not a storage-buffer load: llvmpipe turns every storage load
// into a bounds-checked scalar loop over the lanes, a texel fetch costs ~2.5x less. The host
// pads the view to whole texels; words outside the row are masked out.
layout(set = 0, binding = 0) uniform usamplerBuffer quads;
layout(std430, set = 0, binding = 1) writeonly buffer Result {
  uint result[];
};

// Mirrored on the host by PercentilePush in gpu/vulkan/percentile_op.cpp.
layout(push_constant) uniform Push {
  uint cols;   // values per row (>= 1)
  uint rank;   // 0-based rank to select, < cols
  uint rows;   // rows in this dispatch (one workgroup each)
  uint first;  // words before the first row in binding 0 (the host aligns the binding)
}
pc;

const uint kGroup = 32u;                  // = local_size_x
const uint kCap = 96u;                    // window candidates per invocation
const uint kPerLane = 32u;                // sample keys per invocation
const uint kSample = kGroup * kPerLane;   // 1024
const uint kDirect = kGroup * kCap / 2u;  // rows this short are their own window
const uint kNanKey = 0xffffffffu;         // every NaN, after +inf (0xff800000)
const uint kFinal = 32u;                  // candidates few enough to rank in one step
const uint kRankers = 8u;  // invocations that rank them (one 8-lane subgroup on lavapipe)
const uint kFinalPerLane = (kFinal + kRankers - 1u) / kRankers;
// Result of a row that needs the exact path: a NaN with a payload value_of never returns (it
// returns only the canonical quiet NaN), so it cannot be mistaken for a result.
const uint kFallback = 0xffffffffu;

shared uint cand[kGroup * kCap];  // 12 KiB: invocation t owns [t * kCap, (t + 1) * kCap)
shared uvec4 part[2][kGroup];     // per-subgroup partials, alternating between reductions
shared uvec4 part_b[2][kGroup];   // the same for the second operand of workgroup_scan
shared uint fin[kFinal];          // the last candidates, contiguous, ranked against each other

uint key_of(uint u) {
  if ((u & 0x7fffffffu) > 0x7f800000u) return kNanKey;
  return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

uint value_of(uint key) {
  if (key > 0xff800000u) return 0x7fc00000u;  // std::numeric_limits<float>::quiet_NaN()
  return (key & 0x80000000u) != 0u ? (key ^ 0x80000000u) : ~key;
}

uint word_at(uint i) {
  return texelFetch(quads, int(i >> 2u))[i & 3u];
}

// Workgroup-wide reductions: one shared slot per subgroup, one barrier. `parity` alternates the
// slot array, so the next reduction may write while a slower subgroup still reads this one.
uvec4 workgroup_add(uvec4 v, inout uint parity) {
  const uvec4 s = subgroupAdd(v);
  if (subgroupElect()) part[parity][gl_SubgroupID] = s;
  barrier();
  uvec4 total = uvec4(0u);
  for (uint j = gl_SubgroupInvocationID; j < gl_NumSubgroups; j += gl_SubgroupSize) {
    total += part[parity][j];
  }
  parity ^= 1u;
  return subgroupAdd(total);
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

// Workgroup sums of `a` and of `b`, and the sum of `b` over the invocations before this one
// (subgroups in gl_SubgroupID order, lanes in order within them: a consistent partition, so
// [before_b, before_b + b) are disjoint slots), with one barrier.
void workgroup_scan(uvec4 a, uvec4 b, inout uint parity, out uvec4 sum_a, out uvec4 sum_b,
                    out uvec4 before_b) {
  const uvec4 sa = subgroupAdd(a);
  const uvec4 sb = subgroupAdd(b);
  if (subgroupElect()) {
    part[parity][gl_SubgroupID] = sa;
    part_b[parity][gl_SubgroupID] = sb;
  }
  barrier();
  uvec4 ta = uvec4(0u);
  uvec4 tb = uvec4(0u);
  uvec4 pb = uvec4(0u);
  for (uint j = gl_SubgroupInvocationID; j < gl_NumSubgroups; j += gl_SubgroupSize) {
    ta += part[parity][j];
    const uvec4 o = part_b[parity][j];
    tb += o;
    if (j < gl_SubgroupID) pb += o;
  }
  parity ^= 1u;
  sum_a = subgroupAdd(ta);
  sum_b = subgroupAdd(tb);
  before_b = subgroupAdd(pb) + subgroupExclusiveAdd(b);
}

// Bucket counts of 8 buckets as 8-bit fields: buckets 0-3 in .x, 4-7 in .y (at most 255 keys
// per invocation per call).
void count_bucket(inout uvec2 acc, uint digit) {
  const uint inc = 1u << ((digit & 3u) * 8u);
  acc += digit < 4u ? uvec2(inc, 0u) : uvec2(0u, inc);
}

// The 8 bucket counts widened to 16-bit fields of a uvec4 (bucket 2j in the low half of
// component j, 2j + 1 in the high half), the layout of the workgroup totals (below 65536).
uvec4 widen_buckets(uvec2 acc) {
  const uvec4 lo8 =
      uvec4(acc.x & 0xffu, (acc.x >> 16u) & 0xffu, acc.y & 0xffu, (acc.y >> 16u) & 0xffu);
  const uvec4 hi8 = uvec4((acc.x >> 8u) & 0xffu, acc.x >> 24u, (acc.y >> 8u) & 0xffu, acc.y >> 24u);
  return lo8 | (hi8 << 16u);
}

// Workgroup totals of the 8 buckets, in the layout of widen_buckets.
uvec4 bucket_totals(uvec2 acc, inout uint parity) {
  return workgroup_add(widen_buckets(acc), parity);
}

uint bucket(uvec4 totals, uint j) {
  return (totals[j >> 1u] >> ((j & 1u) * 16u)) & 0xffffu;
}

// The last bucket t with (keys in buckets < t) <= r; `before` returns that count.
uint bucket_of_rank(uvec4 totals, uint r, out uint before) {
  uint cum = 0u;
  uint t = 0u;
  before = 0u;
  for (uint j = 0u; j < 8u; ++j) {
    if (cum <= r) {
      t = j;
      before = cum;
    }
    cum += bucket(totals, j);
  }
  return t;
}

void main() {
  const uint row = gl_WorkGroupID.x;
  if (row >= pc.rows) return;  // uniform over the workgroup
  const uint tid = gl_LocalInvocationID.x;
  const uint n = pc.cols;
  const uint rank = pc.rank;
  const uint base = pc.first + row * n;  // the row's first word
  uint parity = 0u;

  // 1. The window [lo, hi] from the sample (or the whole key range for short rows).
  uint lo = 0u;
  uint hi = 0xffffffffu;
  if (n > kDirect) {
    uint smp[kPerLane];
    for (uint s = 0u; s < kPerLane; ++s) {
      const uint pos = s * kGroup + tid;  // floor(pos * n / kSample) without overflow
      smp[s] = key_of(word_at(base + pos * (n / kSample) + (pos * (n % kSample)) / kSample));
    }
    // Sample ranks [a, b] to bracket: the rank's expected place -/+ 3 binomial deviations.
    const float q = (float(rank) + 0.5) / float(n);
    const float center = q * float(kSample);
    const float margin = 3.0 * sqrt(float(kSample) * q * (1.0 - q)) + 3.0;
    const int a = int(floor(center - margin));
    const int b = int(ceil(center + margin));
    uvec2 m = uvec2(0xffffffffu, 0u);
    for (uint s = 0u; s < kPerLane; ++s) m = uvec2(min(m.x, smp[s]), max(m.y, smp[s]));
    m = workgroup_min_max(m, parity);
    lo = m.x;
    hi = m.y;
    uint below = 0u;  // sample keys < lo
    for (uint step = 0u; step < 6u && hi != lo && (a >= 0 || b < int(kSample)); ++step) {
      const uint range = hi - lo;
      const uint shift = uint(max(findMSB(range) - 2, 0));  // (range >> shift) < 8
      uvec2 acc = uvec2(0u);
      for (uint s = 0u; s < kPerLane; ++s) {
        const uint d = smp[s] - lo;  // keys below lo wrap above range
        if (d <= range) count_bucket(acc, d >> shift);
      }
      const uvec4 totals = bucket_totals(acc, parity);
      uint before_a = 0u, before_b = 0u;
      const uint ta = a >= 0 ? bucket_of_rank(totals, uint(a) - below, before_a) : 0u;
      uint new_hi = hi;
      if (b < int(kSample)) {  // bucket tb holds sample rank b, so it starts at or below hi
        const uint end = lo + (bucket_of_rank(totals, uint(b) - below, before_b) << shift);
        new_hi = end + min((1u << shift) - 1u, hi - end);
      }
      const uint new_lo = lo + (ta << shift);
      below += before_a;
      lo = new_lo;
      hi = new_hi;
      if (hi - lo > range / 2u) break;  // the bracket no longer shrinks
    }
    if (a < 0) lo = 0u;
    if (b >= int(kSample)) hi = 0xffffffffu;
  }

  // 2. One pass: keys below the window, the window's keys into this invocation's list, and the
  //    first 8-bucket step of 3. over the window on the way.
  const uint own = tid * kCap;
  const uint width = hi - lo;
  const uint shift = uint(max(findMSB(width) - 2, 0));  // (width >> shift) < 8
  uint below = 0u;
  uint fill = 0u;
  uvec2 acc = uvec2(0u);  // bucket counts (valid unless this list overflows)
  const uint end = base + n;
  for (uint qi = base / 4u + tid; qi * 4u < end; qi += kGroup) {
    const uvec4 u = texelFetch(quads, int(qi));
    const uint i = qi * 4u;
    for (uint c = 0u; c < 4u; ++c) {
      if (i + c >= base && i + c < end) {
        const uint key = key_of(u[c]);
        below += key < lo ? 1u : 0u;
        const uint d = key - lo;  // keys below lo wrap above width
        if (d <= width) {
          cand[own + min(fill, kCap - 1u)] = key;
          fill += 1u;
          count_bucket(acc, d >> shift);
        }
      }
    }
  }
  uvec4 counts;     // keys below the window, in it, lists overflowed
  uvec4 totals;     // keys in each of the 8 buckets of the window
  uvec4 before_me;  // the same, over the invocations before this one
  workgroup_scan(uvec4(below, fill, fill > kCap ? 1u : 0u, 0u), widen_buckets(acc), parity, counts,
                 totals, before_me);

  if (counts.z != 0u || rank < counts.x || rank - counts.x >= counts.y) {
    // Uniform: the window missed or overflowed. Flag the row; the host runs the exact radix
    // select of shaders/percentile_fallback.comp over the flagged rows.
    if (tid == 0u) result[row] = kFallback;
    return;
  }
  // 3. Select among the candidates: rank r within [lo, hi], 8 buckets a step (each step drops
  //    the candidates outside the bucket the previous one kept), until the bucket holding the
  //    rank is a single key or holds at most kFinal candidates; those are then gathered into
  //    fin and ranked against each other in one step.
  uint r = rank - counts.x;
  uint count = fill;  // this invocation's candidates cand[own, own + count)
  uint step_shift = shift;
  uint before = 0u;
  uint t = bucket_of_rank(totals, r, before);
  r -= before;
  lo += t << step_shift;
  hi = lo + min((1u << step_shift) - 1u, hi - lo);
  uint c = bucket(totals, t);        // candidates in the kept bucket
  uint slot = bucket(before_me, t);  // this invocation's first slot of them in fin
  if (hi != lo && c > kFinal) {
    // A do-while: lavapipe runs a loop body at least once (masked where no lane takes it),
    // so a loop that tests first would cost one dead step per row.
    do {
      const uint range = hi - lo;
      step_shift = uint(max(findMSB(range) - 2, 0));  // (range >> step_shift) < 8
      uvec2 step_acc = uvec2(0u);
      uint kept = 0u;
      for (uint j = 0u; j < count; ++j) {
        const uint k = cand[own + j];
        const uint d = k - lo;
        if (d <= range) {
          if (kept != j) cand[own + kept] = k;
          kept += 1u;
          count_bucket(step_acc, d >> step_shift);
        }
      }
      count = kept;
      uvec4 unused;
      workgroup_scan(uvec4(0u), widen_buckets(step_acc), parity, unused, totals, before_me);
      t = bucket_of_rank(totals, r, before);
      r -= before;
      lo += t << step_shift;
      hi = lo + min((1u << step_shift) - 1u, hi - lo);
      c = bucket(totals, t);
      slot = bucket(before_me, t);
    } while (hi != lo && c > kFinal);
  }
  if (hi == lo) {  // uniform: every candidate left is the key
    if (tid == 0u) result[row] = value_of(lo);
    return;
  }
  // Rank by counting: the kept candidates at fin[0, c), this invocation's own ones from `slot`
  // on. Candidate x is the key iff (candidates < x) <= r < (candidates <= x); ties make several
  // invocations find the same key and write the same value.
  const uint range = hi - lo;
  for (uint j = 0u; j < count; ++j) {
    const uint k = cand[own + j];
    if (k - lo <= range) {
      fin[slot] = k;
      slot += 1u;
    }
  }
  barrier();
  // Only the first kRankers invocations rank, kFinalPerLane candidates each: the others' loop
  // has no trips, which lavapipe turns into one masked trip, so the c shared-memory loads (each
  // executed lane by lane even at a uniform address) are paid by one subgroup instead of four.
  uint mine[kFinalPerLane];
  uint less[kFinalPerLane];
  uint equal[kFinalPerLane];
  for (uint i = 0u; i < kFinalPerLane; ++i) {
    mine[i] = fin[min(tid + i * kRankers, c - 1u)];
    less[i] = 0u;
    equal[i] = 0u;
  }
  const uint trips = tid < kRankers ? c : 0u;
  for (uint j = 0u; j < trips; ++j) {
    const uint v = fin[j];
    for (uint i = 0u; i < kFinalPerLane; ++i) {
      less[i] += v < mine[i] ? 1u : 0u;
      equal[i] += v == mine[i] ? 1u : 0u;
    }
  }
  for (uint i = 0u; i < kFinalPerLane; ++i) {
    if (tid < kRankers && tid + i * kRankers < c && less[i] <= r && r < less[i] + equal[i]) {
      result[row] = value_of(mine[i]);
    }
  }
}
