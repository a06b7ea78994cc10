#version 450
// Uniform-grid nearest-neighbour squared distances for the Chamfer/Hausdorff kernel: the grid
// method of the Vulkan backend (the brute-force method is chamfer_hausdorff.comp; the exact
// definitions are in geometry/chamfer_hausdorff.h). The host builds one grid per target shape
// and documents the search in gpu/point_grid.h; grid_nearest_sq in gpu/point_grid.cpp is its
// reference, and this shader follows it line by line, so it returns the same float32 minimum.
//
// One invocation per query point; workgroups are flattened over (job, block of 64 queries) as
// in chamfer_hausdorff.comp. No shared memory, barriers or subgroup operations.

layout(local_size_x = 64) in;

struct Grid {
  float ox;
  float oy;
  float oz;
  float h;
  uint dx;
  uint dy;
  uint dz;
  uint cell_offset;   // first entry in cell_start
  uint point_offset;  // first sorted point (in points)
  uint count;
  uint pad0;
  uint pad1;
};

// The layout of chamfer_hausdorff.comp's Job (one host struct serves both), the target set
// named by its grid.
struct Job {
  uint query_offset;  // first query point in `queries` (in points)
  uint query_count;   // >= 1
  uint grid;          // target grid
  uint unused;
  uint out_offset;  // first result slot of this job
  uint pad0;
  uint pad1;
  uint pad2;
};

layout(std430, set = 0, binding = 0) readonly buffer Queries {
  float queries[];
};
layout(std430, set = 0, binding = 1) readonly buffer Sorted {
  float sorted[];
};
layout(std430, set = 0, binding = 2) readonly buffer CellStart {
  uint cell_start[];
};
layout(std430, set = 0, binding = 3) readonly buffer Grids {
  Grid grids[];
};
layout(std430, set = 0, binding = 4) readonly buffer Jobs {
  Job jobs[];
};
layout(std430, set = 0, binding = 5) writeonly buffer Result {
  float result[];
};

// Mirrored on the host by ChamferPush in gpu/vulkan_backend.cpp.
layout(push_constant) uniform Push {
  uint groups_per_job;  // ceil(largest query_count / 64)
  uint num_jobs;
  uint pad0;
  uint pad1;
}
pc;

const uint kGroup = 64u;
const float kShellSlack = 1e-3;  // gpu/point_grid.h

vec3 q;
float best;
uint point_base;

// Points of cells [first, last] (cell_start indices): contiguous in the sorted order.
void scan_run(uint first, uint last) {
  const uint end = cell_start[last + 1u];
  for (uint i = cell_start[first]; i < end; ++i) {
    const uint k = 3u * (point_base + i);
    const float ex = q.x - sorted[k];
    const float ey = q.y - sorted[k + 1u];
    const float ez = q.z - sorted[k + 2u];
    best = min(best, ex * ex + ey * ey + ez * ez);
  }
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
  const Job job = jobs[j];
  const uint qi = block * kGroup + gl_LocalInvocationID.x;
  if (qi >= job.query_count) return;
  const uint at = 3u * (job.query_offset + qi);
  q = vec3(queries[at], queries[at + 1u], queries[at + 2u]);
  const Grid g = grids[job.grid];
  best = uintBitsToFloat(0x7f800000u);  // +inf
  point_base = g.point_offset;
  if (g.count > 0u) {
    const ivec3 dims = ivec3(g.dx, g.dy, g.dz);
    const vec3 f = floor((q - vec3(g.ox, g.oy, g.oz)) / g.h);
    const ivec3 c = ivec3(clamp(f, vec3(-1048576.0), vec3(1048576.0)));
    const ivec3 below = -c, above = c - (dims - 1);
    const int r0 =
        max(0, max(max(max(below.x, above.x), max(below.y, above.y)), max(below.z, above.z)));
    const vec3 origin = vec3(g.ox, g.oy, g.oz);
    const float inf = uintBitsToFloat(0x7f800000u);
    for (int r = r0;; ++r) {
      const int z_end = min(c.z + r, dims.z - 1), y_end = min(c.y + r, dims.y - 1);
      const int x0 = max(c.x - r, 0), x1 = min(c.x + r, dims.x - 1);
      if (x0 <= x1) {
        for (int z = max(c.z - r, 0); z <= z_end; ++z) {
          const bool z_face = z == c.z - r || z == c.z + r;
          const float gz = gap(origin.z, g.h, z, q.z);
          for (int y = max(c.y - r, 0); y <= y_end; ++y) {
            // Rows and cells that cannot hold a point nearer than best are skipped.
            const float gy = gap(origin.y, g.h, y, q.y);
            const float yz = gy * gy + gz * gz;
            if (yz >= best) continue;
            const uint row = g.cell_offset + uint(dims.x * (y + dims.y * z));
            if (z_face || y == c.y - r || y == c.y + r) {
              int xa = x0, xb = x1;
              if (best < inf) {
                const float s = sqrt(best - yz);
                xa = max(xa, int(max(floor((q.x - s - origin.x) / g.h), -1048576.0)));
                xb = min(xb, int(min(floor((q.x + s - origin.x) / g.h), 1048576.0)));
              }
              if (xa <= xb) scan_run(row + uint(xa), row + uint(xb));
            } else {
              const int xa = c.x - r, xb = c.x + r;
              if (xa >= 0) {
                const float gx = gap(origin.x, g.h, xa, q.x);
                if (gx * gx + yz < best) scan_run(row + uint(xa), row + uint(xa));
              }
              if (r > 0 && xb <= dims.x - 1) {
                const float gx = gap(origin.x, g.h, xb, q.x);
                if (gx * gx + yz < best) scan_run(row + uint(xb), row + uint(xb));
              }
            }
          }
        }
      }
      // Distance to the nearest face of the visited block that has cells beyond it.
      float bound = inf;
      // (Per axis by hand: llvmpipe spills dynamically indexed vectors to memory.)
      if (c.x - r > 0) bound = min(bound, q.x - (origin.x + float(c.x - r) * g.h));
      if (c.x + r < dims.x - 1) bound = min(bound, origin.x + float(c.x + r + 1) * g.h - q.x);
      if (c.y - r > 0) bound = min(bound, q.y - (origin.y + float(c.y - r) * g.h));
      if (c.y + r < dims.y - 1) bound = min(bound, origin.y + float(c.y + r + 1) * g.h - q.y);
      if (c.z - r > 0) bound = min(bound, q.z - (origin.z + float(c.z - r) * g.h));
      if (c.z + r < dims.z - 1) bound = min(bound, origin.z + float(c.z + r + 1) * g.h - q.z);
      if (bound == inf) break;  // the block covers the grid
      bound -= kShellSlack * g.h;
      if (bound > 0.0 && best <= bound * bound) break;
    }
  }
  result[job.out_offset + qi] = best;
}
