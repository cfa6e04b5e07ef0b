/* Distance weights (host/weights/weights.c; reference ref/weights.c): one
 * work-item per point, a row of handle_count weights out. Handle h is the
 * union of segments offsets[h] .. offsets[h+1] (two float4 ends each, w
 * unused; a point when the ends are equal). Two passes over the handles,
 * the normalising sum and then the row, so the row is written once and no
 * per-point array is needed. */

static float segment_distance(float3 x, float3 a, float3 b) {
  const float3 ab = b - a, ax = x - a;
  const float ll = dot(ab, ab);
  const float t = ll > 0.0f ? clamp(dot(ax, ab) / ll, 0.0f, 1.0f) : 0.0f;
  return length(ax - t * ab);
}

static float handle_distance(float3 x, uint h, __global const float4 *seg, __global const uint *offsets) {
  float best = INFINITY;
  for (uint s = offsets[h]; s < offsets[h + 1]; ++s) best = fmin(best, segment_distance(x, seg[2 * s].xyz, seg[2 * s + 1].xyz));
  return best;
}

/* nearest != 0: 1 for the nearest handle (the lower index on ties);
 * else 1 / ((d inv_scale)^power + eps), normalised. */
__kernel void distance_weights(uint n, uint handles, int nearest, float power, float eps, float inv_scale,
                               __global const float *points, __global const float4 *seg,
                               __global const uint *offsets, __global float *w) {
  const size_t p = get_global_id(0);
  if (p >= n) return;
  const float3 x = vload3(p, points);
  float sum = 0.0f, best = INFINITY;
  uint arg = 0;
  for (uint h = 0; h < handles; ++h) {
    const float d = handle_distance(x, h, seg, offsets);
    if (d < best) best = d, arg = h;
    sum += 1.0f / (pow(d * inv_scale, power) + eps);
  }
  __global float *row = w + p * handles;
  if (nearest) {
    for (uint h = 0; h < handles; ++h) row[h] = h == arg ? 1.0f : 0.0f;
    return;
  }
  const float inv = 1.0f / sum;
  for (uint h = 0; h < handles; ++h) row[h] = inv / (pow(handle_distance(x, h, seg, offsets) * inv_scale, power) + eps);
}
