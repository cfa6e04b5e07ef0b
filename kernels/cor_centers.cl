/* Optimised centers of rotation (Le & Hodgins 2016), the precompute: the
 * similarity-weighted sums of sub-triangle centroids for one distinct
 * weight vector per work-item (host/skin/cor.c builds the tables).
 *
 * A term of s(w_i, w_t) needs the joint pair (j, k) in both weight
 * vectors, so the sub-triangles are listed per joint pair and work-item u
 * visits only the lists of its own pairs:
 *   pair_ids / pair_w [offsets[u] .. offsets[u+1]): u's pairs (j < k) that
 *       some sub-triangle has, with u's weights (w_uj, w_uk);
 *   groups [group_offsets[p] .. group_offsets[p+1]): pair p's entries,
 *       LANES (4, 8 or 16) per group, as six vectors (w_tj, w_tk, area, cx,
 *       cy, cz), the lanes being LANES sub-triangles (padding lanes have
 *       area 0).
 * out[u] = (sum f c, sum f) with f = w_uj w_uk w_tj w_tk exp(-d^2/sigma^2)
 * area, d = w_uj w_tk - w_uk w_tj. The lanes are explicit vectors so that
 * PoCL's vectoriser gets its width from the data (16 on a CPU device, 4 on
 * a GPU; docs/perf.md). A vertex can sum 10^5 terms: each lane sums BLOCK
 * groups plainly, and the block sums are compensated (Kahan). */

#define DF_INLINE inline __attribute__((always_inline))
#define BLOCK 32u /* groups summed plainly before a compensated add */

#if LANES == 4
typedef float4 vec;
DF_INLINE float lanes_sum(vec x) { return (x.s0 + x.s1) + (x.s2 + x.s3); }
#elif LANES == 8
typedef float8 vec;
DF_INLINE float lanes_sum(vec x) { return ((x.s0 + x.s1) + (x.s2 + x.s3)) + ((x.s4 + x.s5) + (x.s6 + x.s7)); }
#else
typedef float16 vec;
DF_INLINE float lanes_sum(vec x) {
  float8 h = x.lo + x.hi;
  return ((h.s0 + h.s1) + (h.s2 + h.s3)) + ((h.s4 + h.s5) + (h.s6 + h.s7));
}
#endif

typedef struct kahan {
  vec sum, comp;
} kahan;

DF_INLINE kahan kahan_add(kahan k, vec x) {
  vec y = x - k.comp;
  vec t = k.sum + y;
  k.comp = (t - k.sum) - y;
  k.sum = t;
  return k;
}

__kernel void cor_centers(uint count, __global const uint *restrict offsets, __global const uint *restrict pair_ids,
                          __global const float2 *restrict pair_w, __global const uint *restrict group_offsets,
                          __global const vec *restrict groups, float inv_sigma2, __global float4 *restrict out) {
  uint u = get_global_id(0);
  if (u >= count) return;
  kahan den = {(vec)(0.0f), (vec)(0.0f)}, nx = den, ny = den, nz = den;
  for (uint p = offsets[u], pe = offsets[u + 1]; p < pe; ++p) {
    uint id = pair_ids[p];
    float2 w = pair_w[p];
    float ww = w.x * w.y;
    for (uint g0 = group_offsets[id], ge = group_offsets[id + 1]; g0 < ge; g0 += BLOCK) {
      /* plain sums over a block of BLOCK groups (each lane: BLOCK positive
       * terms, error <= BLOCK eps), compensated across blocks */
      vec bden = (vec)(0.0f), bx = bden, by = bden, bz = bden;
      for (uint g = g0, gb = min(ge, g0 + BLOCK); g < gb; ++g) {
        __global const vec *e = groups + 6 * (size_t)g;
        vec wj = e[0], wk = e[1];
        vec d = w.x * wk - w.y * wj;
        vec f = ww * wj * wk * e[2] * exp(-d * d * inv_sigma2);
        bden += f;
        bx = fma(f, e[3], bx);
        by = fma(f, e[4], by);
        bz = fma(f, e[5], bz);
      }
      den = kahan_add(den, bden);
      nx = kahan_add(nx, bx);
      ny = kahan_add(ny, by);
      nz = kahan_add(nz, bz);
    }
  }
  out[u] = (float4)(lanes_sum(nx.sum), lanes_sum(ny.sum), lanes_sum(nz.sum), lanes_sum(den.sum));
}
