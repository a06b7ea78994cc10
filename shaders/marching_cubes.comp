#version 450
// Marching cubes (CPU reference and the exact output definition: geometry/kernels/marching_cubes.h) for a
// batch of grids in one dispatch per pass. The unit of work is an item: a segment of 32 samples
// k in [32 s, 32 s + 32) of a row r = i * ny + j of one grid; item (r, s) of grid g is number
// item_start(g) + r * segs + s, so the items of all grids are one range. Workgroup w serves grid
// w / groups_per_grid, so everything about the grid is uniform (on lavapipe a uniform load is one
// scalar load, a varying one a loop over the lanes), and its invocations stride over the grid's
// items (the host may launch few workgroups: on lavapipe each costs a few microseconds of
// thread-pool overhead). Three passes, separated by barriers on the host:
//   signs (shaders/marching_cubes_signs.comp): mask[item] bit b = sample (i, j, 32 s + b) is
//     inside (value < iso); bits past nz are 0 in every row, so XORs of neighbouring rows never
//     see them. Rows of samples are 4-aligned (stride nz rounded up to 4); where nz % 4 == 0
//     the kernels read the caller's own array.
//   mode 1 (count), a row (i, j) per invocation, its segments in order, from the masks of the
//     row and its neighbours (i + 1, j), (i, j + 1), (i + 1, j + 1): per item, the crossed x-,
//     y- and z-edges whose lower end lies in it (popcounts of XORs) and the triangles of its
//     cubes (case table, only cubes neither all inside nor all outside); the item's record
//     holds the row's counts before it, (x-, y-, z-edges, triangles), and the row's record its
//     totals (vertices, triangles, x-edges, y-edges). Items with any vertex or triangle are
//     appended to their grid's active list.
//   scan (shaders/scan.comp): the row records of the batch, then one zero record, get the
//     exclusive scans of their vertex and triangle totals. Vertex order is key order
//     ((i * ny + j) * 3 + axis) * nz + k, so the first vertex of the (row, axis, segment) run is
//     the row's scanned vertex count, plus the row's x-edges for axis >= 1 and its y-edges for
//     axis 2, plus the item's record for that axis; triangles go in cube order, so an item's
//     first triangle is the row's scanned triangle count plus the item's record.
//   mode 2 (generate), over the active items only: each crossed edge writes (i | axis << 30, j,
//     k, t bits) at its vertex index, t = (iso - v0) / (v1 - v0) in float32 (exactly 0 or 1
//     where an end equals iso); each cube writes its triangles, in table order, as vertex
//     indices relative to its grid: a cube edge's index is the start of the (row, axis,
//     segment) run holding it plus the popcount of the crossed edges below it (the start of the
//     next segment's run where the edge is the first past this segment).
// On llvmpipe every buffer access is a loop over the lanes, so the number of accesses is what a
// pass costs: inputs are read through texel buffers (cheaper than storage loads there), outputs
// written as uvec4s, the count pass writes a record per item and one per row (4 counts per item
// before) and the scan reads one record per row (4 words per item before).
// The host maps (i, j, k, t) to positions through the box in double, so positions differ from
// the CPU (t in double) only by the float32 rounding of t: |dV| <= ~1e-6 spacing for ordinary
// data. Code is laid out for llvmpipe, which runs both sides of every branch under a lane mask:
// few branches, each pass's loop separate, the signs pass in a shader of its own. Subgroup
// operations: ballot only (the list append), for any subgroup size.

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require

layout(local_size_x = 256) in;

layout(set = 0, binding = 0) uniform samplerBuffer values;  // all grids, padded rows, rgba32f
// [0, kGridBase) the case table, two words per case c: the edges of its triangles, 4 bits each
// (edges 0-7 in word 2c, 8-14 in word 2c + 1) and the triangle count in bits 28-31 of word
// 2c + 1; [kGridBase, + 8 * num_grids) the grid table (fields below); from pc.mask_base the
// masks (one word per item); the records, counters and lists where the push constants say
// (McLayout in gpu/vulkan/marching_cubes_op.cpp).
layout(std430, set = 0, binding = 1) buffer Work {
  uint work[];
};
layout(std430, set = 0, binding = 2) writeonly buffer Verts {
  uvec4 verts[];
};
layout(std430, set = 0, binding = 3) writeonly buffer Tris {
  uvec4 tris[];
};  // w unused
// Views of the work buffer: words (r32ui), the case table's word pairs (rg32ui: words 2c,
// 2c + 1 = texel c, one fetch per case) and records (rgba32ui; written through work4).
layout(set = 0, binding = 4) uniform usamplerBuffer work_ro;
layout(set = 0, binding = 5) uniform usamplerBuffer cases;
layout(set = 0, binding = 6) uniform usamplerBuffer records;
layout(std430, set = 0, binding = 7) writeonly buffer Work4 {
  uvec4 work4[];
};
uint rd(uint w) {
  return texelFetch(work_ro, int(w)).x;
}
uvec4 record(uint r) {
  return texelFetch(records, int(r));
}

// Mirrored on the host by MarchingCubesPush in gpu/vulkan/marching_cubes_op.cpp.
layout(push_constant) uniform Push {
  uint mode;             // 1 count, 2 generate (0: signs, marching_cubes_signs.comp)
  uint num_grids;        // entries of the grid table
  uint groups_per_grid;  // workgroups serving each grid
  uint active_lists;     // work word of the active-item lists (one per grid, at item_start)
  float iso;
  uint mask_base;      // work word of mask[0]
  uint item_records;   // record (4 words) of item 0 of the batch
  uint row_records;    // record of row 0 of the batch (rows of all grids, then one zero)
  uint active_counts;  // work word of the active-item counters (one per grid), then flags
  uint last_texel;     // the last texel of `values` (marching_cubes_signs.comp)
  uint pad0;
  uint pad1;
}
pc;

const uint kGridBase = 512u;
// Grid table fields (host mirror: McGrid in gpu/vulkan/marching_cubes_op.cpp).
const uint kNx = 0u, kNy = 1u, kNz = 2u, kSegs = 3u, kValueOffset = 4u, kItemStart = 5u,
           kRowStart = 6u;

// The workgroup's grid, and in mode 2 its first vertex in the batch (all uniform, loaded before
// any branch: on lavapipe only such a load is a single scalar load).
uint nx, ny, nz, segs, value_offset, item_start, row_start, grid_v;
uint active_count, active_list;  // work words of the grid's active-item counter and list

// Bits [0, n) for n in [0, 32].
uint low_bits(uint n) {
  return n >= 32u ? 0xffffffffu : (1u << n) - 1u;
}

// Sample number v of the values (selects, not a dynamic index: llvmpipe would spill the vector).
float sample_at(uint v) {
  vec4 t = texelFetch(values, int(v / 4u));
  uint c = v % 4u;
  return c == 0u ? t.x : (c == 1u ? t.y : (c == 2u ? t.z : t.w));
}

// The sign one sample further along z: bit b of the result = bit b + 1 of the item's mask m,
// bit 31 from the next segment's mask (0 past the row's end).
uint shifted(uint m, uint next) {
  return (m >> 1) | (next << 31);
}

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
  uint i, j, k0, r, rel, s0;
  uint m00, m10, m01, m11, u00, u10, u01, u11;
  uint ex00, ey00, ez00, mixed, zvalid;
};

// The masks of item (i, j, s) and of its rows (i + 1, j), (i, j + 1), (i + 1, j + 1), at
// mb = the item's mask word. Branch-free: past the grid's last row the loads fall back to the
// item's own row (and classify drops them).
uvec4 masks_at(uint i, uint j, uint mb) {
  uint ox = i + 1u < nx ? ny * segs : 0u, oy = j + 1u < ny ? segs : 0u;
  return uvec4(rd(mb), rd(mb + ox), rd(mb + oy), rd(mb + ox + oy));
}

// Item (i, j, s) = number rel of the grid from its masks w (masks_at) and those of the next
// segment v (only bit 0 is used; anything past the row's last segment).
Item classify(uint i, uint j, uint s, uint rel, uvec4 w, uvec4 v) {
  Item it;
  it.i = i;
  it.j = j;
  it.rel = rel;
  it.r = i * ny + j;
  it.k0 = 32u * s;
  it.s0 = value_offset + it.r * ((nz + 3u) & ~3u) + it.k0;  // sample (i, j, k0)
  bool hx = i + 1u < nx, hy = j + 1u < ny, hs = s + 1u < segs;
  uint w00 = w.x, w10 = w.y, w01 = w.z, w11 = w.w;
  uint v00 = v.x, v10 = v.y, v01 = v.z, v11 = v.w;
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
  return it;
}

uint code_of(Item it, uint b) {
  return cube_code(b, it.m00, it.m10, it.m01, it.m11, it.u00, it.u10, it.u01, it.u11);
}

// Mode 1: the item's counts (x-, y-, z-edges, triangles); an item with any vertex or triangle
// joins its grid's list of active items (one atomic per subgroup; the list's order does not
// matter, as every item writes at its own offsets).
uvec4 count_item(Item it) {
  uint nt = 0u;
  uint mixed = it.mixed;
  while (mixed != 0u) {
    uint b = uint(findLSB(mixed));
    mixed &= mixed - 1u;
    nt += texelFetch(cases, int(code_of(it, b))).y >> 28;
  }
  bool busy = (it.ex00 | it.ey00 | it.ez00 | it.mixed) != 0u;
  uvec4 ballot = subgroupBallot(busy);
  uint first = 0u;
  if (subgroupElect()) first = atomicAdd(work[active_count], subgroupBallotBitCount(ballot));
  first = subgroupBroadcastFirst(first);
  if (busy) work[active_list + first + subgroupBallotExclusiveBitCount(ballot)] = it.rel;
  return uvec4(bitCount(it.ex00), bitCount(it.ey00), bitCount(it.ez00), nt);
}

// The scanned starts (b) and crossed-edge bits (e) of the runs holding a cube's 12 edges: x-edges
// of rows (i, j) and (i, j + 1), y-edges of (i, j) and (i + 1, j), z-edges of all four rows.
struct Runs {
  uint bx0, bx1, by0, by1, bz00, bz10, bz01, bz11;
  uint ex00, ex01, ey00, ey10, ez00, ez10, ez01, ez11;
};

// Vertex index, relative to the grid, of cube edge e of the cube at k0 + b: the scanned start of
// the (row, axis, segment) run holding it plus the popcount of the crossed edges below it (the
// start of the next segment's run where the edge is the first past this segment). Cube edge
// e = 4 * axis + m (geometry/kernels/marching_cubes_table.h): m holds the lower end's offsets along the
// two other axes, the lower axis in bit 0 (x: dy | dz << 1, y: dx | dz << 1, z: dx | dy << 1).
uint vertex_of(Runs u, uint e, uint b) {
  uint axis = e >> 2, m = e & 3u;
  bool lo = (m & 1u) != 0u, hi = (m & 2u) != 0u;
  uint bz = lo ? (hi ? u.bz11 : u.bz10) : (hi ? u.bz01 : u.bz00);
  uint ez = lo ? (hi ? u.ez11 : u.ez10) : (hi ? u.ez01 : u.ez00);
  uint base = axis == 0u ? (lo ? u.bx1 : u.bx0) : (axis == 1u ? (lo ? u.by1 : u.by0) : bz);
  uint run = axis == 0u ? (lo ? u.ex01 : u.ex00) : (axis == 1u ? (lo ? u.ey10 : u.ey00) : ez);
  uint dk = axis == 2u ? 0u : m >> 1;
  return base + bitCount(run & low_bits(b + dk)) - grid_v;
}

// Mode 2, after shaders/scan.comp scanned the row records.
void generate_item(Item it) {
  uint row = row_start + it.r, item = item_start + it.rel;
  uvec4 r00 = record(pc.row_records + row), c00 = record(pc.item_records + item);
  // The crossed edges in key order (x, y, then z, each by k), in one loop (one body for
  // llvmpipe to run, not three): each writes (i | axis << 30, j, k, t bits) at its index.
  uint bx0 = r00.x + c00.x, by0 = r00.x + r00.z + c00.y, bz00 = r00.x + r00.z + r00.w + c00.z;
  uint i0 = bx0, i1 = by0, i2 = bz00;
  uint e0 = it.ex00, e1 = it.ey00, e2 = it.ez00;
  while ((e0 | e1 | e2) != 0u) {
    uint axis = e0 != 0u ? 0u : (e1 != 0u ? 1u : 2u);
    uint e = axis == 0u ? e0 : (axis == 1u ? e1 : e2);
    uint index = axis == 0u ? i0 : (axis == 1u ? i1 : i2);
    uint b = uint(findLSB(e));
    uint pz = (nz + 3u) & ~3u;  // the row stride
    uint step = axis == 0u ? pz * ny : (axis == 1u ? pz : 1u);
    float v0 = sample_at(it.s0 + b), v1 = sample_at(it.s0 + b + step);
    float t = (pc.iso - v0) / (v1 - v0);
    verts[index] = uvec4(it.i | (axis << 30), it.j, it.k0 + b, floatBitsToUint(t));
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
  // all four rows (mixed cubes exist only where rows i + 1 and j + 1 do).
  uint sx = ny * segs;  // items from row (i, j) to row (i + 1, j)
  uvec4 r10 = record(pc.row_records + row + ny), c10 = record(pc.item_records + item + sx);
  uvec4 r01 = record(pc.row_records + row + 1u), c01 = record(pc.item_records + item + segs);
  uvec4 r11 = record(pc.row_records + row + ny + 1u);
  uvec4 c11 = record(pc.item_records + item + sx + segs);
  Runs u;
  u.bx0 = bx0;
  u.by0 = by0;
  u.bz00 = bz00;
  u.bx1 = r01.x + c01.x;
  u.by1 = r10.x + r10.z + c10.y;
  u.bz10 = r10.x + r10.z + r10.w + c10.z;
  u.bz01 = r01.x + r01.z + r01.w + c01.z;
  u.bz11 = r11.x + r11.z + r11.w + c11.z;
  u.ex00 = it.ex00;
  u.ey00 = it.ey00;
  u.ez00 = it.ez00;
  u.ex01 = it.m01 ^ it.m11;
  u.ey10 = it.m10 ^ it.m11;
  u.ez10 = (it.m10 ^ it.u10) & it.zvalid;
  u.ez01 = (it.m01 ^ it.u01) & it.zvalid;
  u.ez11 = (it.m11 ^ it.u11) & it.zvalid;
  // The item's triangles in one loop, cube after cube in table order (one loop body for
  // llvmpipe, not a loop per cube); every mixed cube has at least one triangle (checked on the
  // host where the table is packed).
  uint out_t = r00.y + c00.w;
  uint mixed = it.mixed, b = 0u, w0 = 0u, w1 = 0u, left = 0u, nib = 0u;
  while (mixed != 0u || left != 0u) {
    if (left == 0u) {
      b = uint(findLSB(mixed));
      mixed &= mixed - 1u;
      uvec2 words = texelFetch(cases, int(code_of(it, b))).xy;
      w0 = words.x;
      w1 = words.y;
      left = w1 >> 28;
      nib = 0u;
    }
    uvec3 e = uvec3(nib, nib + 1u, nib + 2u);
    uvec3 edges = mix((uvec3(w1) >> (4u * (e - 8u))) & 15u, (uvec3(w0) >> (4u * e)) & 15u,
                      lessThan(e, uvec3(8u)));
    tris[out_t] =
        uvec4(vertex_of(u, edges.x, b), vertex_of(u, edges.y, b), vertex_of(u, edges.z, b), 0u);
    ++out_t;
    nib += 3u;
    --left;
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
  row_start = work[gb + kRowStart];
  active_count = pc.active_counts + g;
  active_list = pc.active_lists + item_start;
  // (Mode 1 reads word 0 of the case table instead of words other invocations are writing.)
  grid_v = work[pc.mode == 2u ? 4u * (pc.row_records + row_start) : 0u];
  uint num_active = work[pc.mode == 2u ? active_count : 0u];
  uint first =
      (gl_WorkGroupID.x - g * pc.groups_per_grid) * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  uint stride = pc.groups_per_grid * gl_WorkGroupSize.x;
  // One loop per mode (llvmpipe runs the other mode's loop once, masked off, not per item).
  if (pc.mode == 1u) {
    // Every item, a row (i, j) per invocation and step, its segments in order: each segment's
    // masks are the previous step's next-segment masks, so an item costs 4 mask reads, not 8.
    uint rows = nx * ny;
    uint i = first / ny, j = first - i * ny;
    uint di = stride / ny, dj = stride - di * ny;
    for (uint r = first; r < rows; r += stride) {
      uint rel = r * segs;
      uint mb = pc.mask_base + item_start + rel;
      uvec4 w = masks_at(i, j, mb);
      uvec4 before = uvec4(0u);  // the row's counts before the segment
      for (uint s = 0u; s < segs; ++s) {
        // Past the last segment the reads land on the next row's first (or the item's own
        // words); classify ignores them there.
        uvec4 v = masks_at(i, j, s + 1u < segs ? mb + s + 1u : mb);
        uvec4 c = count_item(classify(i, j, s, rel + s, w, v));
        work4[pc.item_records + item_start + rel + s] = before;
        before += c;
        w = v;
      }
      work4[pc.row_records + row_start + r] =
          uvec4(before.x + before.y + before.z, before.w, before.x, before.y);
      j += dj;
      i += di;
      if (j >= ny) {
        j -= ny;
        ++i;
      }
    }
  } else {
    // The active items only.
    for (uint q = first; q < num_active; q += stride) {
      uint rel = rd(active_list + q);
      uint r = rel / segs, s = rel - r * segs;
      uint i = r / ny, j = r - i * ny;
      uint mb = pc.mask_base + item_start + rel;
      uvec4 w = masks_at(i, j, mb);
      uvec4 v = masks_at(i, j, s + 1u < segs ? mb + 1u : mb);
      generate_item(classify(i, j, s, rel, w, v));
    }
  }
}
