/* Blendshapes: X = X0 + sum_i beta_i B_i. The dense pass treats positions
 * (or normals) as one flat float array and each work-item BLOCK float8s of
 * it:
 *   out[j] = base[j] + sum_{a < active} w[a] * D_target[a][j]
 * a pure streaming sum whose SIMD width is the float8 (PoCL does not
 * vectorise across work-items). Only targets with a non-zero weight are in the active list.
 * Sparse targets add their deltas afterwards, one launch per target (its
 * indices are unique, so no two work-items write the same vertex). Normals
 * are renormalised per vertex at the end. */

#ifndef BLOCK
#define BLOCK 32
#endif

/* Work-item g owns float8s [g BLOCK, (g + 1) BLOCK). The deltas are stored
 * by blocks, every dense target's block g after another
 * (deltas[(g dense + t) BLOCK + b]), so a work-item reads one contiguous
 * run of dense x BLOCK float8s, not one stream per target (52 for a face
 * rig: docs/perf.md). n8 is a multiple of BLOCK. */
__kernel void blend_dense(uint n8, uint dense, uint active, __global const uint *restrict target,
                          __global const float *restrict w, __global const float8 *restrict base,
                          __global const float8 *restrict deltas, __global float8 *restrict out) {
  const uint j0 = get_global_id(0) * BLOCK;
  if (j0 >= n8) return;
  float8 acc[BLOCK];
  for (uint b = 0; b < BLOCK; ++b) acc[b] = base[j0 + b];
  for (uint a = 0; a < active; ++a) {
    const float8 wa = (float8)(w[a]);
    __global const float8 *d = deltas + ((size_t)(j0 / BLOCK) * dense + target[a]) * BLOCK;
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
