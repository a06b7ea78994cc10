#version 450
// Brute-force nearest-neighbour squared distances for the Chamfer/Hausdorff kernel (the CPU
// reference and the exact definitions are in geometry/kernels/chamfer_hausdorff.h). One directed job is
// "every point of a query set against every point of a target set"; the host
// (gpu/vulkan/chamfer_op.cpp) runs both directions of every shape pair as jobs, many per dispatch,
// and reduces the per-point minima in double there (mean of sqrt, mean of squares, max).
//
// Layout: all shapes of both stacks live in one resident buffer of packed xyz float32 triples;
// a job names its query and target sets by point offset and count, and where its results go.
// Workgroups are flattened over (job, block of 128 query points): workgroup w serves job
// w / groups_per_job, queries [128 (w % groups_per_job), +128). The target set is streamed
// through shared memory in tiles of 128 points; each invocation keeps the minimum over the
// tiles of its query's squared distance, computed in float32 (differences in float, then the sum
// of squares), and writes it to result[out_offset + query]. Every branch around a barrier is
// uniform over the workgroup (it depends on the job and the tile only).
// No subgroup operations, so nothing depends on the subgroup size.

layout(local_size_x = 128) in;

struct Job {
  uint query_offset;   // first query point (in points, not floats)
  uint query_count;    // >= 1
  uint target_offset;  // first target point
  uint target_count;   // >= 1
  uint out_offset;     // first result slot of this job
  uint pad0;
  uint pad1;
  uint pad2;
};

layout(std430, set = 0, binding = 0) readonly buffer Points { float points[]; };
layout(std430, set = 0, binding = 1) readonly buffer Jobs { Job jobs[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Result { float result[]; };

// Mirrored on the host by ChamferPush in gpu/vulkan/chamfer_op.cpp.
layout(push_constant) uniform Push {
  uint groups_per_job;  // ceil(largest query_count / 128)
  uint num_jobs;        // jobs in this dispatch
  uint pad0;
  uint pad1;
} pc;

const uint kGroup = 128u;

shared vec3 tile[kGroup];

void main() {
  const uint j = gl_WorkGroupID.x / pc.groups_per_job;
  if (j >= pc.num_jobs) return;  // uniform over the workgroup
  const uint block = gl_WorkGroupID.x % pc.groups_per_job;
  const Job job = jobs[j];
  if (block * kGroup >= job.query_count) return;  // uniform: this job has fewer queries
  const uint tid = gl_LocalInvocationID.x;
  const uint q = block * kGroup + tid;
  const bool in_range = q < job.query_count;

  vec3 p = vec3(0.0);
  if (in_range) {
    const uint i = 3u * (job.query_offset + q);
    p = vec3(points[i], points[i + 1u], points[i + 2u]);
  }
  float best = uintBitsToFloat(0x7f800000u);  // +inf
  for (uint t0 = 0u; t0 < job.target_count; t0 += kGroup) {
    const uint t = t0 + tid;
    if (t < job.target_count) {
      const uint i = 3u * (job.target_offset + t);
      tile[tid] = vec3(points[i], points[i + 1u], points[i + 2u]);
    }
    barrier();
    const uint m = min(kGroup, job.target_count - t0);
    for (uint k = 0u; k < m; ++k) {
      const vec3 d = p - tile[k];
      best = min(best, d.x * d.x + d.y * d.y + d.z * d.z);
    }
    barrier();  // the tile is read by all before the next one overwrites it
  }
  if (in_range) result[job.out_offset + q] = best;
}
