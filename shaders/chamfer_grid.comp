#version 450
// Uniform-grid nearest-neighbour squared distances for the Chamfer/Hausdorff kernel: the grid
// method of the Vulkan backend (the brute-force method is chamfer_hausdorff.comp; the exact
// definitions are in geometry/kernels/chamfer_hausdorff.h). The host builds one grid per target shape
// and documents the search in gpu/point_grid.h; grid_nearest_sq in gpu/point_grid.cpp is its
// reference, and this shader follows it line by line, so it returns the same float32 minimum.
//
// One invocation per query point; workgroups are flattened over (job, block of 64 queries) as
// in chamfer_hausdorff.comp. No shared memory, barriers or subgroup operations.
//
// Written for llvmpipe (lavapipe), where this method runs: every storage-buffer load there is a
// scalar loop over the 8 SIMD lanes with a bounds check, a texel fetch a cheaper gather (~2.5x
// per read, docs/benchmarks.md), so every input is a texel buffer and each fetch brings what it
// can: a whole point (xyzw), both ends of a cell's run, a third of a job. llvmpipe also runs both
// sides of every branch under a mask and every loop at least once, so a row of the shell search
// is one loop over at most two runs of points (a face run, or the shell's two end cells) rather
// than an if/else around separate loops.

layout(local_size_x = 64) in;

// The sorted points of every grid (A's shapes then B's), xyz (w unused); queries are read from
// here too (the host dispatches them in sorted order).
layout(set = 0, binding = 0) uniform samplerBuffer points;
// Texel c = (cell_start[c], cell_start[c + 1]) of the host's cell_start (gpu/point_grid.h): one
// fetch gives a cell's run, two a run of cells.
layout(set = 0, binding = 1) uniform usamplerBuffer cells;
// Three texels per job, mirrored on the host by GridJob in gpu/vulkan/chamfer_op.cpp:
// (query_first, query_count, out_offset, point_offset), (origin.xyz, h) as float bits,
// (dims.xyz, cell_offset). query_first and point_offset are texels of `points`.
layout(set = 0, binding = 2) uniform usamplerBuffer jobs;
layout(std430, set = 0, binding = 3) writeonly buffer Result {
  float result[];
};

// Mirrored on the host by ChamferPush in gpu/vulkan/chamfer_op.cpp.
layout(push_constant) uniform Push {
  uint groups_per_job;  // ceil(largest query_count / 64)
  uint num_jobs;
  uint pad0;
  uint pad1;
}
pc;

const uint kGroup = 64u;
const float kShellSlack = 1e-3;  // gpu/point_grid.h

// Squared distance, as grid_nearest_sq (gpu/point_grid.cpp) and the brute force compute it.
float dist_sq(vec3 q, vec3 p) {
  const float ex = q.x - p.x;
  const float ey = q.y - p.y;
  const float ez = q.z - p.z;
  return ex * ex + ey * ey + ez * ez;
}

// Distance from coordinate v to the slab of cell i (origin o, side h) along one axis.
float gap(float o, float h, int i, float v) {
  const float lo = o + float(i) * h;
  const float hi = o + float(i + 1) * h;
  return max(0.0, max(lo - v, v - hi));
}

void main() {
  const uint j = gl_WorkGroupID.x / pc.groups_per_job;
  if (j >= pc.num_jobs) return;
  const uint block = gl_WorkGroupID.x % pc.groups_per_job;
  const int jt = 3 * int(j);
  const uvec4 job = texelFetch(jobs, jt);
  const uint qi = block * kGroup + gl_LocalInvocationID.x;
  if (qi >= job.y) return;
  const vec3 q = texelFetch(points, int(job.x + qi)).xyz;
  const vec4 box = uintBitsToFloat(texelFetch(jobs, jt + 1));
  const uvec4 shape = texelFetch(jobs, jt + 2);
  const vec3 origin = box.xyz;
  const float h = box.w;
  const int point_base = int(job.w);
  const int cell_base = int(shape.w);
  const ivec3 dims = ivec3(shape.xyz);
  const float inf = uintBitsToFloat(0x7f800000u);
  float best = inf;
  // (An empty shape's grid is one cell with no points: the search below finds none and stops.)
  const vec3 f = floor((q - origin) / h);
  const ivec3 c = ivec3(clamp(f, vec3(-1048576.0), vec3(1048576.0)));
  const ivec3 below = -c, above = c - (dims - 1);
  const int r0 =
      max(0, max(max(max(below.x, above.x), max(below.y, above.y)), max(below.z, above.z)));
  // A first bound, before any shell: the target points on either side of q's cell in the sorted
  // order (its first point, or the next non-empty cell's along x, and the one before), so the
  // first shell's rows are trimmed from the start (an empty own cell, ~1 in 3, left best = inf
  // for a whole shell). Any target point bounds the minimum, which stays exact.
  {
    const ivec3 cc = clamp(c, ivec3(0), dims - 1);
    const uint first = texelFetch(cells, cell_base + cc.x + dims.x * (cc.y + dims.y * cc.z)).x;
    const uint count = texelFetch(cells, cell_base + dims.x * dims.y * dims.z - 1).y;
    if (count > 0u) {
      best = min(dist_sq(q, texelFetch(points, point_base + int(min(first, count - 1u))).xyz),
                 dist_sq(q, texelFetch(points, point_base + int(max(first, 1u) - 1u)).xyz));
    }
  }
  // The first step visits the whole block of radius max(r0, 1), every row a face (the own cell
  // alone first cost a step, a row and a bound, of ~11 rows per query, for next to no query
  // that it settled); then shells.
  const int r_first = max(r0, 1);
  for (int r = r_first;; ++r) {
    const int z_end = min(c.z + r, dims.z - 1), y_end = min(c.y + r, dims.y - 1);
    const int x0 = max(c.x - r, 0), x1 = min(c.x + r, dims.x - 1);
    if (x0 <= x1) {
      for (int z = max(c.z - r, 0); z <= z_end; ++z) {
        const bool z_face = r == r_first || z == c.z - r || z == c.z + r;
        const float gz = gap(origin.z, h, z, q.z);
        for (int y = max(c.y - r, 0); y <= y_end; ++y) {
          // Rows and cells that cannot hold a point nearer than best are skipped.
          const float gy = gap(origin.y, h, y, q.y);
          const float yz = gy * gy + gz * gz;
          if (yz >= best) continue;
          // The cells of the row within s = sqrt(best - yz) of q in x, [lo, hi] (one computation
          // for every row: llvmpipe would run both sides of a face / end-cell branch): a face of
          // the shell takes the run [max(x0, lo), min(x1, hi)]; any other row its end cells
          // c.x - r and c.x + r where they lie in [lo, hi] (c.x itself always does).
          const float s = sqrt(best - yz);
          const int lo = int(max(floor((q.x - s - origin.x) / h), -1048576.0));
          const int hi = int(min(floor((q.x + s - origin.x) / h), 1048576.0));
          const bool face = z_face || y == c.y - r || y == c.y + r;
          const int xa = face ? max(x0, lo) : c.x - r;
          const int xb = face ? min(x1, hi) : c.x + r;
          const bool take_a = face ? xa <= xb : xa >= max(lo, 0);
          const bool take_b = !face && xb <= min(hi, dims.x - 1);
          const int row = cell_base + dims.x * (y + dims.y * z);
          const uvec2 run_a = texelFetch(cells, row + clamp(xa, 0, dims.x - 1)).xy;
          const uvec2 run_b = texelFetch(cells, row + clamp(xb, 0, dims.x - 1)).xy;
          // Points [first_a, end_a) then [first_b, end_b) (both within the shape).
          const uint first_a = run_a.x;
          const uint end_a = take_a ? (face ? run_b.y : run_a.y) : first_a;
          const uint first_b = run_b.x;
          const uint end_b = take_b ? run_b.y : first_b;
          const uint len_a = end_a - first_a;
          const uint len = len_a + (end_b - first_b);
          for (uint i = 0u; i < len; ++i) {
            const uint k = i < len_a ? first_a + i : first_b + (i - len_a);
            best = min(best, dist_sq(q, texelFetch(points, point_base + int(k)).xyz));
          }
        }
      }
    }
    // Distance to the nearest face of the visited block that has cells beyond it.
    float bound = inf;
    // (Per axis by hand: llvmpipe spills dynamically indexed vectors to memory.)
    if (c.x - r > 0) bound = min(bound, q.x - (origin.x + float(c.x - r) * h));
    if (c.x + r < dims.x - 1) bound = min(bound, origin.x + float(c.x + r + 1) * h - q.x);
    if (c.y - r > 0) bound = min(bound, q.y - (origin.y + float(c.y - r) * h));
    if (c.y + r < dims.y - 1) bound = min(bound, origin.y + float(c.y + r + 1) * h - q.y);
    if (c.z - r > 0) bound = min(bound, q.z - (origin.z + float(c.z - r) * h));
    if (c.z + r < dims.z - 1) bound = min(bound, origin.z + float(c.z + r + 1) * h - q.z);
    if (bound == inf) break;  // the block covers the grid
    bound -= kShellSlack * h;
    if (bound > 0.0 && best <= bound * bound) break;
  }
  result[job.z + qi] = best;
}
