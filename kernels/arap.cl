/* As-rigid-as-possible surface modelling (Sorkine & Alexa 2007): the local
 * step (per-vertex covariance and its closest rotation) and the right-hand
 * side of the global step, for the spokes energy and the spokes-and-rims
 * energy (Chao et al. 2010). docs/algorithms.md has the equations.
 *
 * Layouts: positions are float4 per vertex (w unused, kept 0); a rotation
 * is three float4 rows (r0, r1, r2; w 0) at R[3i .. 3i+2]. The ring of
 * vertex i is ring_cols[ring_offsets[i] .. ring_offsets[i+1]) with cotan
 * weights ring_w (w_ij = -L_ij). For rims, vertex i's triangles are
 * vt[vt_offsets[i] .. vt_offsets[i+1]), triangle t has corners
 * tris[t] (uint4, w unused) and half-cotangents tw[t] (float4: .x for the
 * edge opposite corner 0, .y opposite 1, .z opposite 2).
 *
 * Every helper is always_inline and has no `restrict` parameters (Oclgrind
 * 21.10; see sparse.cl and skin_common.clh). */
/* lanes.clh and rotation.clh come first (mat3, closest_rotation, closest_rotation8). */

/* For tests: the closest rotation of each of n 3x3 matrices (3 float4 rows each). */
__kernel void closest_rotations(uint n, __global const float4 *restrict S, __global float4 *restrict R) {
  uint i = get_global_id(0);
  if (i >= n) return;
  store_rot(R, i, closest_rotation(load_rot(S, i)));
}

/* Local step, spokes: S_i = sum_j w_ij e_ij e'_ij^T, e = p_i - p_j (rest),
 * e' = x_i - x_j (current); R_i = closest rotation. */
/* The covariance S_i of vertex i: spokes (its one-ring) and spokes and
 * rims (every edge of its triangles). Shared by the per-vertex kernels and
 * the lanes kernels below; no `restrict` (inlined helpers, Oclgrind). */
DF_INLINE mat3 covariance_spokes(uint i, __global const uint *ring_offsets, __global const uint *ring_cols,
                                 __global const float *ring_w, __global const float4 *rest,
                                 __global const float4 *cur) {
  float4 pi = rest[i], xi = cur[i];
  mat3 s = mat3_zero();
  for (uint k = ring_offsets[i], e = ring_offsets[i + 1]; k < e; ++k) {
    uint j = ring_cols[k];
    add_outer(&s, ring_w[k], pi - rest[j], xi - cur[j]);
  }
  return s;
}

DF_INLINE mat3 covariance_rims(uint i, __global const uint *vt_offsets, __global const uint *vt,
                               __global const uint4 *tris, __global const float4 *tw, __global const float4 *rest,
                               __global const float4 *cur) {
  mat3 s = mat3_zero();
  for (uint k = vt_offsets[i], e = vt_offsets[i + 1]; k < e; ++k) {
    uint t = vt[k];
    uint4 c = tris[t];
    float4 w = tw[t];
    float4 p0 = rest[c.x], p1 = rest[c.y], p2 = rest[c.z];
    float4 x0 = cur[c.x], x1 = cur[c.y], x2 = cur[c.z];
    add_outer(&s, w.x, p1 - p2, x1 - x2); /* edge opposite corner 0 */
    add_outer(&s, w.y, p2 - p0, x2 - x0);
    add_outer(&s, w.z, p0 - p1, x0 - x1);
  }
  return s;
}

/* The energy of vertex i's cell under its rotation r, sum w |f - r e|^2
 * over the cell's edges (e rest, f current). The current positions come
 * as float pairs (cur + lo: the host's doubles split), so the difference
 * of two nearby positions keeps the doubles' digits and the energy is the
 * double iterate's to float rounding of the terms, not of the positions
 * (the relative-change rule and the rounding floor rest on that). */
DF_INLINE float4 cur_diff(uint a, uint b, __global const float4 *cur, __global const float4 *lo) {
  return (cur[a] - cur[b]) + (lo[a] - lo[b]);
}

DF_INLINE float edge_energy(float w, mat3 r, float4 e, float4 f) {
  float4 g = f - mat3_vec(r, e);
  return w * dot(g, g);
}

DF_INLINE float energy_spokes(uint i, __global const uint *ring_offsets, __global const uint *ring_cols,
                              __global const float *ring_w, __global const float4 *rest, __global const float4 *cur,
                              __global const float4 *lo, mat3 r) {
  float4 pi = rest[i];
  float q = 0.0f;
  for (uint k = ring_offsets[i], e = ring_offsets[i + 1]; k < e; ++k) {
    uint j = ring_cols[k];
    q += edge_energy(ring_w[k], r, pi - rest[j], cur_diff(i, j, cur, lo));
  }
  return q;
}

DF_INLINE float energy_rims(uint i, __global const uint *vt_offsets, __global const uint *vt, __global const uint4 *tris,
                            __global const float4 *tw, __global const float4 *rest, __global const float4 *cur,
                            __global const float4 *lo, mat3 r) {
  float q = 0.0f;
  for (uint k = vt_offsets[i], e = vt_offsets[i + 1]; k < e; ++k) {
    uint t = vt[k];
    uint4 c = tris[t];
    float4 w = tw[t];
    float4 p0 = rest[c.x], p1 = rest[c.y], p2 = rest[c.z];
    q += edge_energy(w.x, r, p1 - p2, cur_diff(c.y, c.z, cur, lo));
    q += edge_energy(w.y, r, p2 - p0, cur_diff(c.z, c.x, cur, lo));
    q += edge_energy(w.z, r, p0 - p1, cur_diff(c.x, c.y, cur, lo));
  }
  return q;
}

/* Each local kernel also writes E[i], vertex i's energy under R_i: the
 * host sums them in double, so R stays on the device. */
__kernel void arap_local_spokes(uint n, __global const uint *restrict ring_offsets,
                                __global const uint *restrict ring_cols, __global const float *restrict ring_w,
                                __global const float4 *restrict rest, __global const float4 *restrict cur,
                                __global float4 *restrict R, __global const float4 *restrict lo,
                                __global float *restrict E) {
  uint i = get_global_id(0);
  if (i >= n) return;
  mat3 r = closest_rotation(covariance_spokes(i, ring_offsets, ring_cols, ring_w, rest, cur));
  store_rot(R, i, r);
  E[i] = energy_spokes(i, ring_offsets, ring_cols, ring_w, rest, cur, lo, r);
}

/* Local step, spokes and rims: every edge of every triangle around i. */
__kernel void arap_local_rims(uint n, __global const uint *restrict vt_offsets, __global const uint *restrict vt,
                              __global const uint4 *restrict tris, __global const float4 *restrict tw,
                              __global const float4 *restrict rest, __global const float4 *restrict cur,
                              __global float4 *restrict R, __global const float4 *restrict lo,
                              __global float *restrict E) {
  uint i = get_global_id(0);
  if (i >= n) return;
  mat3 r = closest_rotation(covariance_rims(i, vt_offsets, vt, tris, tw, rest, cur));
  store_rot(R, i, r);
  E[i] = energy_rims(i, vt_offsets, vt, tris, tw, rest, cur, lo, r);
}

/* Right-hand side, spokes: for a free vertex i,
 *   b_i = sum_j (w_ij / 2) (R_i + R_j) (p_i - p_j) + sum_{j fixed} w_ij x_j
 * (the second sum moves the fixed columns of L to the right), for the
 * free vertices only: row r of b is free_list[r]'s, the reduced system's
 * row order, so the solve takes b as it is. */
__kernel void arap_rhs_spokes(uint nfree, __global const uint *restrict free_list,
                              __global const uint *restrict ring_offsets, __global const uint *restrict ring_cols,
                              __global const float *restrict ring_w, __global const uchar *restrict fixed,
                              __global const float4 *restrict rest, __global const float4 *restrict cur,
                              __global const float4 *restrict R, __global float4 *restrict b) {
  const uint r = get_global_id(0);
  if (r >= nfree) return;
  const uint i = free_list[r];
  /* sum_j w R_i d_ij = R_i sum_j w d_ij: one product per vertex; and
     sum_j w R_j d_ij as three running sums of row_k(R_j) * (w d_ij),
     elementwise, added across at the end: no horizontal dot per
     neighbour (6 of them per neighbour made this kernel cost as much as
     a CG iteration's SpMV) */
  float4 pi = rest[i], sd = (float4)(0.0f), a0 = sd, a1 = sd, a2 = sd, fx = sd;
  for (uint k = ring_offsets[i], e = ring_offsets[i + 1]; k < e; ++k) {
    uint j = ring_cols[k];
    float w = ring_w[k];
    float4 wd = w * (pi - rest[j]);
    sd += wd;
    a0 = fma(R[3 * j], wd, a0), a1 = fma(R[3 * j + 1], wd, a1), a2 = fma(R[3 * j + 2], wd, a2);
    if (fixed[j]) fx += w * cur[j];
  }
  float4 acc = 0.5f * (mat3_vec(load_rot(R, i), sd) + row_sums(a0, a1, a2)) + fx;
  acc.w = 0.0f;
  b[r] = acc;
}

/* Right-hand side, spokes and rims: b_a = sum_{t at a} sum_{b in t, b != a}
 * w^t_ab ((R_t0 + R_t1 + R_t2) / 3) (p_a - p_b) + sum_{j fixed} w_aj x_j,
 * for the free vertices in free_list's order (as arap_rhs_spokes). */
__kernel void arap_rhs_rims(uint nfree, __global const uint *restrict free_list,
                            __global const uint *restrict vt_offsets, __global const uint *restrict vt,
                            __global const uint4 *restrict tris, __global const float4 *restrict tw,
                            __global const uint *restrict ring_offsets, __global const uint *restrict ring_cols,
                            __global const float *restrict ring_w, __global const uchar *restrict fixed,
                            __global const float4 *restrict rest, __global const float4 *restrict cur,
                            __global const float4 *restrict R, __global float4 *restrict b) {
  const uint r = get_global_id(0);
  if (r >= nfree) return;
  const uint a = free_list[r];
  float4 acc = (float4)(0.0f);
  float4 pa = rest[a], a0 = acc, a1 = acc, a2 = acc;
  for (uint k = vt_offsets[a], e = vt_offsets[a + 1]; k < e; ++k) {
    uint t = vt[k];
    uint4 c = tris[t];
    float4 w = tw[t];
    mat3 r0 = load_rot(R, c.x), r1 = load_rot(R, c.y), r2 = load_rot(R, c.z);
    mat3 rs;
    rs.r0 = (r0.r0 + r1.r0 + r2.r0) * (1.0f / 3.0f);
    rs.r1 = (r0.r1 + r1.r1 + r2.r1) * (1.0f / 3.0f);
    rs.r2 = (r0.r2 + r1.r2 + r2.r2) * (1.0f / 3.0f);
    /* the two edges of t at a: (a, b) with weight of the corner opposite */
    uint bb, cc;
    float wb, wc;
    if (c.x == a) bb = c.y, cc = c.z, wb = w.z, wc = w.y;      /* edge 0-1 opposite 2, edge 0-2 opposite 1 */
    else if (c.y == a) bb = c.z, cc = c.x, wb = w.x, wc = w.z; /* edge 1-2 opposite 0, edge 1-0 opposite 2 */
    else bb = c.x, cc = c.y, wb = w.y, wc = w.x;               /* edge 2-0 opposite 1, edge 2-1 opposite 0 */
    float4 et = wb * (pa - rest[bb]) + wc * (pa - rest[cc]);
    a0 = fma(rs.r0, et, a0), a1 = fma(rs.r1, et, a1), a2 = fma(rs.r2, et, a2);
  }
  acc = row_sums(a0, a1, a2); /* sum_t R_t e_t, the rows added across once (as the spokes kernel) */
  for (uint k = ring_offsets[a], e = ring_offsets[a + 1]; k < e; ++k)
    if (fixed[ring_cols[k]]) acc += ring_w[k] * cur[ring_cols[k]];
  acc.w = 0.0f;
  b[r] = acc;
}

/* ------------------------------------------------------------------------
 * The local step with 8 vertices per work-item in the lanes of float8 (CPU
 * devices; host/arap.c picks it, DF_ARAP_KERNEL=lanes|vertex overrides):
 * PoCL does not vectorise code written in float4 across work-items, so the
 * SIMD width has to be in the code. closest_rotation8 (rotation.clh) is the
 * same one-sided Jacobi SVD as closest_rotation, with every branch a
 * select. */
/* closest_rotations with 8 matrices per work-item (for the tests). */
__kernel void closest_rotations8(uint n, __global const float4 *restrict S, __global float4 *restrict R) {
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  float sv[9][8], (*svp)[8] = sv;
  zero_lanes(svp);
  for (uint l = 0; l < 8 && i0 + l < n; ++l) put_lane(svp, l, load_rot(S, i0 + l));
  rotations_of_lanes(svp, R, i0, n);
}

__kernel void arap_local_spokes8(uint n, __global const uint *restrict ring_offsets,
                                 __global const uint *restrict ring_cols, __global const float *restrict ring_w,
                                 __global const float4 *restrict rest, __global const float4 *restrict cur,
                                 __global float4 *restrict R, __global const float4 *restrict lo,
                                 __global float *restrict E) {
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  float sv[9][8], (*svp)[8] = sv;
  zero_lanes(svp);
  for (uint l = 0; l < 8 && i0 + l < n; ++l)
    put_lane(svp, l, covariance_spokes(i0 + l, ring_offsets, ring_cols, ring_w, rest, cur));
  rotations_of_lanes(svp, R, i0, n);
  for (uint l = 0; l < 8 && i0 + l < n; ++l)
    E[i0 + l] = energy_spokes(i0 + l, ring_offsets, ring_cols, ring_w, rest, cur, lo, load_rot(R, i0 + l));
}

__kernel void arap_local_rims8(uint n, __global const uint *restrict vt_offsets, __global const uint *restrict vt,
                               __global const uint4 *restrict tris, __global const float4 *restrict tw,
                               __global const float4 *restrict rest, __global const float4 *restrict cur,
                               __global float4 *restrict R, __global const float4 *restrict lo,
                               __global float *restrict E) {
  const uint i0 = get_global_id(0) * 8;
  if (i0 >= n) return;
  float sv[9][8], (*svp)[8] = sv;
  zero_lanes(svp);
  for (uint l = 0; l < 8 && i0 + l < n; ++l) put_lane(svp, l, covariance_rims(i0 + l, vt_offsets, vt, tris, tw, rest, cur));
  rotations_of_lanes(svp, R, i0, n);
  for (uint l = 0; l < 8 && i0 + l < n; ++l)
    E[i0 + l] = energy_rims(i0 + l, vt_offsets, vt, tris, tw, rest, cur, lo, load_rot(R, i0 + l));
}
