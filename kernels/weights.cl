/* Distance weights (host/weights/weights.c; reference ref/weights.c): one
 * work-item per point, a row of handle_count weights out. Handle h is the
 * union of segments offsets[h] .. offsets[h+1] (two float4 ends each, w
 * unused; a point when the ends are equal). Distances stay squared: (d s)^p is
 * (d^2 s^2)^(p/2), the square itself for p = 2 (no pow: with pow and
 * sqrt, 1M points x 64 handles took 40 s on PoCL, perf/bench_weights.c). */

static float segment_distance2(float3 x, float3 a, float3 b) {
  const float3 ab = b - a, ax = x - a;
  const float ll = dot(ab, ab);
  const float t = ll > 0.0f ? clamp(dot(ax, ab) / ll, 0.0f, 1.0f) : 0.0f;
  const float3 e = ax - t * ab;
  return dot(e, e);
}

static float handle_distance2(float3 x, uint h, __global const float4 *seg, __global const uint *offsets) {
  float best = INFINITY;
  for (uint s = offsets[h]; s < offsets[h + 1]; ++s) best = fmin(best, segment_distance2(x, seg[2 * s].xyz, seg[2 * s + 1].xyz));
  return best;
}

/* (d^2 scale2)^(p/2): square (p = 2) or through exp2 / log2 */
static float power_of(float d2, float scale2, int square, float half_power) {
  const float q = d2 * scale2;
  return square ? q : (q > 0.0f ? exp2(half_power * log2(q)) : 0.0f);
}

/* nearest != 0: 1 for the nearest handle (the lower index on ties);
 * else 1 / ((d inv_scale)^power + eps), normalised. The unnormalised row
 * is written, then scaled in place: the second pass reads what the first
 * left in the cache instead of computing every distance again (3.7 s ->
 * see docs/perf.md for 1M points x 64 handles). */
__kernel void distance_weights(uint n, uint handles, int nearest, int square, float half_power, float eps,
                               float scale2, __global const float *points, __global const float4 *seg,
                               __global const uint *offsets, __global float *w) {
  const size_t p = get_global_id(0);
  if (p >= n) return;
  const float3 x = vload3(p, points);
  __global float *row = w + p * handles;
  float sum = 0.0f, best = INFINITY;
  uint arg = 0;
  for (uint h = 0; h < handles; ++h) {
    const float d2 = handle_distance2(x, h, seg, offsets);
    if (d2 < best) best = d2, arg = h;
    const float v = 1.0f / (power_of(d2, scale2, square, half_power) + eps);
    row[h] = v;
    sum += v;
  }
  if (nearest) {
    for (uint h = 0; h < handles; ++h) row[h] = h == arg ? 1.0f : 0.0f;
    return;
  }
  const float inv = 1.0f / sum;
  for (uint h = 0; h < handles; ++h) row[h] *= inv;
}

/* The same when every handle is one segment (point handles, a skeleton
 * whose joints have at most one child), eight handles per float8 lane
 * block: sa holds per block the ends' x, y, z as six float8 (the last
 * block padded with copies of segment 0). The row's sum and the nearest
 * handle are kept per lane and reduced once at the end: summed lane by
 * lane, their dependent scalar chains (64 adds a point at 64 handles) cost
 * more than the distances. Full blocks are written with vstore8, the lanes
 * of a partial one by name (through a private array filled by vstore8 and
 * read back by index, Oclgrind saw uninitialised values). The nearest
 * handle's tie goes to the lower index: within a lane the earlier block
 * (strict <), across lanes the lower index. */
#define DW_LANE(c) \
  if (c < lanes) row[8 * k + c] = v.s##c;
__kernel void distance_weights_lanes(uint n, uint handles, int nearest, int square, float half_power, float eps,
                                     float scale2, __global const float *points, __global const float8 *sa,
                                     __global float *w) {
  const size_t p = get_global_id(0);
  if (p >= n) return;
  const float3 x = vload3(p, points);
  __global float *row = w + p * handles;
  const uint blocks = (handles + 7) / 8, full = handles / 8;
  const int8 lane = (int8)(0, 1, 2, 3, 4, 5, 6, 7);
  float8 acc = (float8)(0.0f), bestv = (float8)(INFINITY);
  int8 argv = (int8)(0);
  for (uint k = 0; k < blocks; ++k) {
    __global const float8 *b = sa + 6 * (size_t)k;
    const float8 abx = b[3] - b[0], aby = b[4] - b[1], abz = b[5] - b[2];
    const float8 axx = (float8)(x.x) - b[0], axy = (float8)(x.y) - b[1], axz = (float8)(x.z) - b[2];
    const float8 ll = abx * abx + aby * aby + abz * abz;
    const float8 t = clamp(select((float8)(0.0f), (axx * abx + axy * aby + axz * abz) / ll, ll > 0.0f), 0.0f, 1.0f);
    const float8 ex = axx - t * abx, ey = axy - t * aby, ez = axz - t * abz;
    const float8 d2 = ex * ex + ey * ey + ez * ez, q = d2 * scale2;
    const float8 pw = square ? q : select((float8)(0.0f), exp2(half_power * log2(q)), q > 0.0f);
    const float8 v = 1.0f / (pw + eps);
    const uint lanes = min(8u, handles - 8 * k);
    const int8 live = lane < (int8)((int)lanes);
    acc += select((float8)(0.0f), v, live);
    const int8 better = live & (d2 < bestv);
    bestv = select(bestv, d2, better);
    argv = select(argv, lane + (int8)(8 * (int)k), better);
    if (lanes == 8) {
      vstore8(v, k, row);
    } else {
      DW_LANE(0) DW_LANE(1) DW_LANE(2) DW_LANE(3) DW_LANE(4) DW_LANE(5) DW_LANE(6)
    }
  }
  if (nearest) {
    float best = bestv.s0;
    int arg = argv.s0;
#define DW_BEST(c) \
    if (bestv.s##c < best || (bestv.s##c == best && argv.s##c < arg)) best = bestv.s##c, arg = argv.s##c;
    DW_BEST(1) DW_BEST(2) DW_BEST(3) DW_BEST(4) DW_BEST(5) DW_BEST(6) DW_BEST(7)
    for (uint k = 0; k < full; ++k) vstore8((float8)(0.0f), k, row);
    for (uint h = 8 * full; h < handles; ++h) row[h] = 0.0f;
    row[arg] = 1.0f;
    return;
  }
  const float4 a4 = acc.lo + acc.hi;
  const float inv = 1.0f / ((a4.x + a4.y) + (a4.z + a4.w));
  for (uint k = 0; k < full; ++k) vstore8(vload8(k, row) * inv, k, row);
  for (uint h = 8 * full; h < handles; ++h) row[h] *= inv;
}
