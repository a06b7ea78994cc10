#version 450
// Marching cubes (CPU reference and the exact output definition: geometry/marching_cubes.h) for a
// batch of grids in one dispatch per pass. The unit of work is an item: a segment of 32 samples
// k in [32 s, 32 s + 32) of a row r = i * ny + j of one grid; item (r, s) of grid g is number
// item_start(g) + r * segs + s, so the items of all grids are one range. Workgroup w serves grid
// w / groups_per_grid, so everything about the grid is uniform (on lavapipe a uniform load is one
// scalar load, a varying one a loop over the lanes), and its invocations stride over the grid's
// items (the host may launch few workgroups: on lavapipe each costs a few microseconds of
// thread-pool overhead). Three passes, separated by barriers on the host:
//   signs (shaders/marching_cubes_signs.comp): mask[item] bit b = sample (i, j, 32 s + b) is
//     inside (value < iso); bits past nz are 0 in every row, so XORs of neighbouring rows never
//     see them.
//   mode 1 (count): from the masks of the item's row and its neighbours (i + 1, j), (i, j + 1),
//     (i + 1, j + 1) in one pass: crossed x-, y- and z-edges whose lower end lies in the item
//     (popcounts of XORs) at counts[vcount(g) + (r * 3 + axis) * segs + s], and the triangle
//     count of its cubes (case table, only cubes neither all inside nor all outside) at
//     counts[tcount(g) + r * segs + s]; items with any vertex or triangle are appended to their
//     grid's active list. Item order is key order ((i * ny + j) * 3 + axis) * nz + k for
//     vertices and cube order for triangles, so exclusive scans of the counts give every item
//     its first vertex and first triangle.
//   mode 2 (generate), over the active items only, after shaders/scan.comp has scanned all
//     counts of the batch in place (the vertex counts of every grid, then the triangle counts,
//     then a final 0): each crossed edge writes (i | axis << 30, j, k, t bits) at its vertex
//     index, t = (iso - v0) / (v1 - v0) in float32 (exactly 0 or 1 where an end equals iso);
//     each cube writes its triangles, in table order, as vertex indices relative to its grid: a
//     cube edge's index is the scanned start of the (row, axis, segment) run holding it plus the
//     popcount of the crossed edges below it (the start of the next segment's run where the edge
//     is the first past this segment).
// The host maps (i, j, k, t) to positions through the box in double, so positions differ from
// the CPU (t in double) only by the float32 rounding of t: |dV| <= ~1e-6 spacing for ordinary
// data. Code is laid out for llvmpipe, which runs both sides of every branch under a lane mask:
// few branches, each pass's loop separate, the signs pass in a shader of its own. Subgroup
// operations: ballot only (the list append), for any subgroup size.

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require

layout(local_size_x = 256) in;

layout(std430, set = 0, binding = 0) readonly buffer Values { float values[]; };  // all grids
// [0, kGridBase) the case table, two words per case c: the edges of its triangles, 4 bits each
// (edges 0-7 in word 2c, 8-14 in word 2c + 1) and the triangle count in bits 28-31 of word
// 2c + 1; [kGridBase, + 8 * num_grids) the grid table (fields below); from pc.mask_base the
// masks (one word per item); the counts and the scan's sums where the grid table says.
layout(std430, set = 0, binding = 1) buffer Work { uint work[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Verts { uint verts[]; };  // 4 words each
layout(std430, set = 0, binding = 3) writeonly buffer Tris { uint tris[]; };    // 3 per triangle

// Mirrored on the host by MarchingCubesPush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint mode;             // 1 count, 2 generate (0: signs, marching_cubes_signs.comp)
  uint num_grids;        // entries of the grid table
  uint groups_per_grid;  // workgroups serving each grid
  uint active_lists;     // work word of the active-item lists (one per grid, at item_start)
  float iso;
  uint mask_base;        // work word of mask[0]
  uint tri_scan_base;    // work word of the first triangle count (its scan = the batch's #V)
  uint active_counts;    // work word of the active-item counters (one per grid)
} pc;

const uint kGridBase = 512u;
// Grid table fields (host mirror: McGrid in gpu/vulkan_backend.cpp).
const uint kNx = 0u, kNy = 1u, kNz = 2u, kSegs = 3u, kValueOffset = 4u, kItemStart = 5u,
           kVcount = 6u, kTcount = 7u;

// The workgroup's grid, and in mode 2 its first vertex in the batch and the batch's #V (all
// uniform, loaded before any branch: on lavapipe only such a load is a single scalar load).
uint nx, ny, nz, segs, value_offset, item_start, vcount, tcount, grid_v, batch_v;
uint active_count, active_list;  // work words of the grid's active-item counter and list

// Bits [0, n) for n in [0, 32].
uint low_bits(uint n) { return n >= 32u ? 0xffffffffu : (1u << n) - 1u; }

// The sign one sample further along z: bit b of the result = bit b + 1 of the item's mask m,
// bit 31 from the next segment's mask (0 past the row's end).
uint shifted(uint m, uint next) { return (m >> 1) | (next << 31); }

// Bit b of the 8 corner masks: the case code of the cube at k = k0 + b.
uint cube_code(uint b, uint m00, uint m10, uint m01, uint m11, uint u00, uint u10, uint u01,
               uint u11) {
  return ((m00 >> b) & 1u) | ((m10 >> b) & 1u) << 1 | ((m01 >> b) & 1u) << 2 |
         ((m11 >> b) & 1u) << 3 | ((u00 >> b) & 1u) << 4 | ((u10 >> b) & 1u) << 5 |
         ((u01 >> b) & 1u) << 6 | ((u11 >> b) & 1u) << 7;
}

// An item's sign masks and crossed edges: m<di><dj> the masks of rows (i + di, j + dj), u the
// same one sample further along z; e<axis><di><dj> the crossed edges of row (i + di, j + dj)
// along an axis (bit b: lower end at k0 + b); mixed the cubes neither all inside nor outside.
struct Item {
  uint i, j, k0, r, rel, s0, vc, tc;
  uint m00, m10, m01, m11, u00, u10, u01, u11;
  uint ex00, ey00, ez00, mixed, zvalid;
};

// Item (i, j, s) = number rel of the grid. Branch-free: past the grid's last row or segment the
// loads fall back to the item's own words and the selects drop them.
Item classify(uint i, uint j, uint s, uint rel) {
  Item it;
  it.i = i;
  it.j = j;
  it.rel = rel;
  it.r = i * ny + j;
  it.k0 = 32u * s;
  it.s0 = value_offset + it.r * nz + it.k0;  // value index of sample (i, j, k0)
  uint mb = pc.mask_base + item_start + rel;
  bool hx = i + 1u < nx, hy = j + 1u < ny, hs = s + 1u < segs;
  uint ox = hx ? ny * segs : 0u, oy = hy ? segs : 0u, os = hs ? 1u : 0u;
  uint w00 = work[mb], w10 = work[mb + ox], w01 = work[mb + oy], w11 = work[mb + ox + oy];
  uint v00 = work[mb + os], v10 = work[mb + ox + os];
  uint v01 = work[mb + oy + os], v11 = work[mb + ox + oy + os];
  it.m00 = w00;
  it.m10 = hx ? w10 : 0u;
  it.m01 = hy ? w01 : 0u;
  it.m11 = (hx && hy) ? w11 : 0u;
  it.zvalid = low_bits(min(32u, nz - 1u - it.k0));  // z-edges and cubes need k + 1 < nz
  it.u00 = shifted(it.m00, hs ? v00 & 1u : 0u);
  it.u10 = shifted(it.m10, hs ? v10 & 1u : 0u);
  it.u01 = shifted(it.m01, hs ? v01 & 1u : 0u);
  it.u11 = shifted(it.m11, hs ? v11 & 1u : 0u);
  it.ex00 = hx ? it.m00 ^ it.m10 : 0u;
  it.ey00 = hy ? it.m00 ^ it.m01 : 0u;
  it.ez00 = (it.m00 ^ it.u00) & it.zvalid;
  uint all_in = it.m00 & it.m10 & it.m01 & it.m11 & it.u00 & it.u10 & it.u01 & it.u11;
  uint any_in = it.m00 | it.m10 | it.m01 | it.m11 | it.u00 | it.u10 | it.u01 | it.u11;
  it.mixed = (hx && hy) ? any_in & ~all_in & it.zvalid : 0u;
  it.vc = vcount + it.r * 3u * segs + s;  // count of (r, axis 0, s)
  it.tc = tcount + rel;
  return it;
}

uint code_of(Item it, uint b) {
  return cube_code(b, it.m00, it.m10, it.m01, it.m11, it.u00, it.u10, it.u01, it.u11);
}

// Mode 1: the item's counts; an item with any vertex or triangle joins its grid's list of
// active items (one atomic per subgroup; the list's order does not matter, as every item
// writes at its own scanned offsets).
void count_item(Item it) {
  work[it.vc] = bitCount(it.ex00);
  work[it.vc + segs] = bitCount(it.ey00);
  work[it.vc + 2u * segs] = bitCount(it.ez00);
  uint nt = 0u;
  uint mixed = it.mixed;
  while (mixed != 0u) {
    uint b = uint(findLSB(mixed));
    mixed &= mixed - 1u;
    nt += work[2u * code_of(it, b) + 1u] >> 28;
  }
  work[it.tc] = nt;
  bool busy = (it.ex00 | it.ey00 | it.ez00 | it.mixed) != 0u;
  uvec4 ballot = subgroupBallot(busy);
  uint first = 0u;
  if (subgroupElect()) first = atomicAdd(work[active_count], subgroupBallotBitCount(ballot));
  first = subgroupBroadcastFirst(first);
  if (busy) work[active_list + first + subgroupBallotExclusiveBitCount(ballot)] = it.rel;
}

// Mode 2, after shaders/scan.comp turned the counts into their exclusive scans.
void generate_item(Item it) {
  // The crossed edges in key order (x, y, then z, each by k), in one loop (one body for
  // llvmpipe to run, not three): each writes (i | axis << 30, j, k, t bits) at its index.
  uint i0 = work[it.vc], i1 = work[it.vc + segs], i2 = work[it.vc + 2u * segs];
  uint bx0 = i0, by0 = i1, bz00 = i2;
  uint e0 = it.ex00, e1 = it.ey00, e2 = it.ez00;
  while ((e0 | e1 | e2) != 0u) {
    uint axis = e0 != 0u ? 0u : (e1 != 0u ? 1u : 2u);
    uint e = axis == 0u ? e0 : (axis == 1u ? e1 : e2);
    uint index = axis == 0u ? i0 : (axis == 1u ? i1 : i2);
    uint b = uint(findLSB(e));
    uint step = axis == 0u ? nz * ny : (axis == 1u ? nz : 1u);
    float v0 = values[it.s0 + b], v1 = values[it.s0 + b + step];
    float t = (pc.iso - v0) / (v1 - v0);
    verts[4u * index] = it.i | (axis << 30);
    verts[4u * index + 1u] = it.j;
    verts[4u * index + 2u] = it.k0 + b;
    verts[4u * index + 3u] = floatBitsToUint(t);
    e &= e - 1u;
    e0 = axis == 0u ? e : e0;
    e1 = axis == 1u ? e : e1;
    e2 = axis == 2u ? e : e2;
    i0 += axis == 0u ? 1u : 0u;
    i1 += axis == 1u ? 1u : 0u;
    i2 += axis == 2u ? 1u : 0u;
  }
  if (it.mixed == 0u) return;

  // Runs of the cube edges: x-edges in rows (i, j + dj), y-edges in rows (i + di, j), z-edges in
  // all four rows; vc + 3 * segs is row (i, j + 1), vc + 3 * sx row (i + 1, j).
  uint sx = ny * segs;
  uint bx1 = work[it.vc + 3u * segs];
  uint by1 = work[it.vc + 3u * sx + segs];
  uint bz10 = work[it.vc + 3u * sx + 2u * segs];
  uint bz01 = work[it.vc + 3u * segs + 2u * segs];
  uint bz11 = work[it.vc + 3u * (sx + segs) + 2u * segs];
  uint ex01 = it.m01 ^ it.m11, ey10 = it.m10 ^ it.m11;
  uint ez10 = (it.m10 ^ it.u10) & it.zvalid, ez01 = (it.m01 ^ it.u01) & it.zvalid;
  uint ez11 = (it.m11 ^ it.u11) & it.zvalid;
  uint out_t = work[it.tc] - batch_v;
  uint mixed = it.mixed;
  while (mixed != 0u) {
    uint b = uint(findLSB(mixed));
    mixed &= mixed - 1u;
    uint code = code_of(it, b);
    uint w0 = work[2u * code], w1 = work[2u * code + 1u];
    uint nt = w1 >> 28;
    for (uint t = 0u; t < 3u * nt; ++t) {
      // Cube edge e = 4 * axis + m (geometry/marching_cubes_table.h): m holds the lower end's
      // offsets along the two other axes, the lower axis in bit 0 (x: dy | dz << 1, y: dx |
      // dz << 1, z: dx | dy << 1).
      uint e = t < 8u ? (w0 >> (4u * t)) & 15u : (w1 >> (4u * (t - 8u))) & 15u;
      uint axis = e >> 2, m = e & 3u;
      bool lo = (m & 1u) != 0u, hi = (m & 2u) != 0u;
      uint bz = lo ? (hi ? bz11 : bz10) : (hi ? bz01 : bz00);
      uint ez = lo ? (hi ? ez11 : ez10) : (hi ? ez01 : it.ez00);
      uint base = axis == 0u ? (lo ? bx1 : bx0) : (axis == 1u ? (lo ? by1 : by0) : bz);
      uint run = axis == 0u ? (lo ? ex01 : it.ex00) : (axis == 1u ? (lo ? ey10 : it.ey00) : ez);
      uint dk = axis == 2u ? 0u : m >> 1;
      tris[3u * out_t + t] = base + bitCount(run & low_bits(b + dk)) - grid_v;
    }
    out_t += nt;
  }
}

void main() {
  uint g = gl_WorkGroupID.x / pc.groups_per_grid;
  uint gb = kGridBase + 8u * g;
  nx = work[gb + kNx];
  ny = work[gb + kNy];
  nz = work[gb + kNz];
  segs = work[gb + kSegs];
  value_offset = work[gb + kValueOffset];
  item_start = work[gb + kItemStart];
  vcount = work[gb + kVcount];
  tcount = work[gb + kTcount];
  active_count = pc.active_counts + g;
  active_list = pc.active_lists + item_start;
  // (Mode 1 reads word 0 of the case table instead of words other invocations are writing.)
  grid_v = work[pc.mode == 2u ? vcount : 0u];
  batch_v = work[pc.mode == 2u ? pc.tri_scan_base : 0u];
  uint num_active = work[pc.mode == 2u ? active_count : 0u];
  uint first = (gl_WorkGroupID.x - g * pc.groups_per_grid) * gl_WorkGroupSize.x +
               gl_LocalInvocationID.x;
  uint stride = pc.groups_per_grid * gl_WorkGroupSize.x;
  // One loop per mode (llvmpipe runs the other mode's loop once, masked off, not per item).
  if (pc.mode == 1u) {
    // Every item, (i, j, s) kept by additions along the stride.
    uint items = nx * ny * segs;
    uint r = first / segs, s = first - r * segs;
    uint i = r / ny, j = r - i * ny;
    uint dr = stride / segs, ds = stride - dr * segs;
    uint di = dr / ny, dj = dr - di * ny;
    for (uint rel = first; rel < items; rel += stride) {
      count_item(classify(i, j, s, rel));
      s += ds;
      j += dj;
      i += di;
      if (s >= segs) {
        s -= segs;
        ++j;
      }
      if (j >= ny) {
        j -= ny;
        ++i;
      }
    }
  } else {
    // The active items only.
    for (uint q = first; q < num_active; q += stride) {
      uint rel = work[active_list + q];
      uint r = rel / segs, s = rel - r * segs;
      uint i = r / ny, j = r - i * ny;
      generate_item(classify(i, j, s, rel));
    }
  }
}
