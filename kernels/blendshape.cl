/* Blendshapes: X = X0 + sum_i beta_i B_i. The dense pass treats positions
 * (or normals) as one flat float array and each work-item one float8 of it:
 *   out[j] = base[j] + sum_{a < active} w[a] * deltas[target[a] * stride + j]
 * (stride = the padded length of one target in float8s), a pure streaming
 * sum whose SIMD width is the float8 (PoCL does not vectorise across
 * work-items). Only targets with a non-zero weight are in the active list.
 * Sparse targets add their deltas afterwards, one launch per target (its
 * indices are unique, so no two work-items write the same vertex). Normals
 * are renormalised per vertex at the end. */

#ifndef BLOCK
#define BLOCK 32
#endif

/* Work-item j owns float8s [j BLOCK, (j + 1) BLOCK): per target it reads
 * BLOCK x 32 contiguous bytes, so the 52 targets of a face rig are not 52
 * interleaved 32-byte streams (3-4x the bandwidth floor with one float8 per
 * work-item; docs/perf.md). n8 and stride are multiples of BLOCK. */
__kernel void blend_dense(uint n8, uint stride, uint active, __global const uint *restrict target,
                          __global const float *restrict w, __global const float8 *restrict base,
                          __global const float8 *restrict deltas, __global float8 *restrict out) {
  const uint j0 = get_global_id(0) * BLOCK;
  if (j0 >= n8) return;
  float8 acc[BLOCK];
  for (uint b = 0; b < BLOCK; ++b) acc[b] = base[j0 + b];
  for (uint a = 0; a < active; ++a) {
    const float8 wa = (float8)(w[a]);
    __global const float8 *d = deltas + (size_t)target[a] * stride + j0;
    for (uint b = 0; b < BLOCK; ++b) acc[b] = fma(wa, d[b], acc[b]);
  }
  for (uint b = 0; b < BLOCK; ++b) out[j0 + b] = acc[b];
}

/* out[3 idx[k] + c] += weight * d[3 k + c] */
__kernel void blend_sparse(uint count, float weight, __global const uint *restrict idx,
                           __global const float *restrict d, __global float *restrict out) {
  uint k = get_global_id(0);
  if (k >= count) return;
  uint v = idx[k];
  out[3 * v] += weight * d[3 * k];
  out[3 * v + 1] += weight * d[3 * k + 1];
  out[3 * v + 2] += weight * d[3 * k + 2];
}

/* unit length per vertex; a zero vector stays zero. Scalars, not float3:
 * Oclgrind 21.10 counts vload3's padding lane as an uninitialised input of
 * length(). */
__kernel void normalize3(uint n, __global float *restrict v) {
  uint i = get_global_id(0);
  if (i >= n) return;
  float x = v[3 * i], y = v[3 * i + 1], z = v[3 * i + 2];
  float l = sqrt(x * x + y * y + z * z);
  if (l > 0.0f) {
    float s = 1.0f / l;
    v[3 * i] = x * s, v[3 * i + 1] = y * s, v[3 * i + 2] = z * s;
  }
}
