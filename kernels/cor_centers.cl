/* Optimised centers of rotation (Le & Hodgins 2016), the precompute: the
 * similarity-weighted sums of sub-triangle centroids for one distinct
 * weight vector per work-item (host/skin/cor.c builds the tables).
 *
 * A term of s(w_i, w_t) needs the joint pair (j, k) in both weight
 * vectors, so the sub-triangles are listed per joint pair and work-item u
 * visits only the lists of its own pairs:
 *   pair_ids / pair_w [offsets[u] .. offsets[u+1]): u's pairs (j < k) that
 *       some sub-triangle has, with u's weights (w_uj, w_uk);
 *   groups [group_offsets[p] .. group_offsets[p+1]): pair p's entries, four
 *       per group, as six float4s (w_tj, w_tk, area, cx, cy, cz), the lanes
 *       being four sub-triangles (padding lanes have area 0).
 * out[u] = (sum f c, sum f) with f = w_uj w_uk w_tj w_tk exp(-d^2/sigma^2)
 * area, d = w_uj w_tk - w_uk w_tj. Lanes are float4 so PoCL's vectoriser
 * gets its width from the data (docs/perf.md); sums are compensated
 * (Kahan), per lane, as a vertex can sum 10^5 terms. */

#define DF_INLINE inline __attribute__((always_inline))

typedef struct kahan4 {
  float4 sum, comp;
} kahan4;

DF_INLINE kahan4 kahan_add(kahan4 k, float4 x) {
  float4 y = x - k.comp;
  float4 t = k.sum + y;
  k.comp = (t - k.sum) - y;
  k.sum = t;
  return k;
}

DF_INLINE float lanes_sum(float4 x) { return dot(x, (float4)(1.0f)); }

__kernel void cor_centers(uint count, __global const uint *restrict offsets, __global const uint *restrict pair_ids,
                          __global const float2 *restrict pair_w, __global const uint *restrict group_offsets,
                          __global const float4 *restrict groups, float inv_sigma2, __global float4 *restrict out) {
  uint u = get_global_id(0);
  if (u >= count) return;
  kahan4 den = {(float4)(0.0f), (float4)(0.0f)}, nx = den, ny = den, nz = den;
  for (uint p = offsets[u], pe = offsets[u + 1]; p < pe; ++p) {
    uint id = pair_ids[p];
    float2 w = pair_w[p];
    float ww = w.x * w.y;
    for (uint g = group_offsets[id], ge = group_offsets[id + 1]; g < ge; ++g) {
      __global const float4 *e = groups + 6 * (size_t)g;
      float4 wj = e[0], wk = e[1];
      float4 d = w.x * wk - w.y * wj;
      float4 f = ww * wj * wk * e[2] * exp(-d * d * inv_sigma2);
      den = kahan_add(den, f);
      nx = kahan_add(nx, f * e[3]);
      ny = kahan_add(ny, f * e[4]);
      nz = kahan_add(nz, f * e[5]);
    }
  }
  out[u] = (float4)(lanes_sum(nx.sum), lanes_sum(ny.sum), lanes_sum(nz.sum), lanes_sum(den.sum));
}
