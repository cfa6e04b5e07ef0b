/* Sparse matrix-vector products for the Laplacian / ARAP solves.
 * CSR (row_offsets, col_indices, values) with one work-item per row, for one
 * right-hand side (float) or three at once (x, y, z of a float4 per row, w
 * unused and kept 0); and ELL for the three-rhs case: `width` slots per row
 * stored slot-major (slot k of row r at k * rows + r, so neighbouring
 * work-items read neighbouring addresses: coalesced on GPUs), padded with
 * value 0 and column = the row itself. */

__kernel void csr_spmv1(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                        __global const float *restrict vals, __global const float *restrict x,
                        __global float *restrict y) {
  uint r = get_global_id(0);
  if (r >= rows) return;
  float s = 0.0f;
  for (uint k = row_offsets[r], e = row_offsets[r + 1]; k < e; ++k) s += vals[k] * x[cols[k]];
  y[r] = s;
}

/* Row r of A times the float4 vector x (three right-hand sides). No
 * `restrict` here: inlining restrict parameters emits
 * llvm.experimental.noalias.scope.decl, which Oclgrind 21.10 cannot run. */
__attribute__((always_inline)) inline float4 csr_row3(uint r, __global const uint *row_offsets,
                                                      __global const uint *cols, __global const float *vals,
                                                      __global const float4 *x) {
  float4 s = (float4)(0.0f);
  for (uint k = row_offsets[r], e = row_offsets[r + 1]; k < e; ++k) s += vals[k] * x[cols[k]];
  return s;
}

__kernel void csr_spmv3(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                        __global const float *restrict vals, __global const float4 *restrict x,
                        __global float4 *restrict y) {
  uint r = get_global_id(0);
  if (r >= rows) return;
  y[r] = csr_row3(r, row_offsets, cols, vals, x);
}

__kernel void ell_spmv3(uint rows, uint width, __global const uint *restrict cols, __global const float *restrict vals,
                        __global const float4 *restrict x, __global float4 *restrict y) {
  uint r = get_global_id(0);
  if (r >= rows) return;
  float4 s = (float4)(0.0f);
  for (uint k = 0; k < width; ++k) {
    uint i = k * rows + r;
    s += vals[i] * x[cols[i]];
  }
  y[r] = s;
}

/* ---- conjugate gradients on three right-hand sides at once ------------
 * Vectors are float4 per row (x, y, z, 0); the three systems share the
 * matrix but have their own scalars, so every scalar is a float4 too and
 * lives on the device: `scal` holds {rz, alpha, beta} (3 float4). The host
 * reads rz back only every few iterations. Reductions are two-stage: each
 * work-group of DOT_WG items writes one partial sum, one work-item adds the
 * partials. */
#ifndef DOT_WG
#define DOT_WG 64
#endif

/* The vectors are allocated with the row count rounded up to DOT_WG and
 * the padding zero, so there is no bounds test (which Oclgrind's
 * uninitialised-value checker misreads as a use of the padding). */
__kernel __attribute__((reqd_work_group_size(DOT_WG, 1, 1))) void dot3_partial(
    uint rows, __global const float4 *restrict a, __global const float4 *restrict b, __global float4 *restrict partial) {
  __local float4 acc[DOT_WG];
  uint r = get_global_id(0), l = get_local_id(0);
  (void)rows;
  acc[l] = a[r] * b[r];
  barrier(CLK_LOCAL_MEM_FENCE);
  for (uint s = DOT_WG / 2; s > 0; s >>= 1) {
    if (l < s) acc[l] += acc[l + s];
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  if (l == 0) partial[get_group_id(0)] = acc[0];
}

/* The CPU shape of the same partial sums (host/sparse.c picks it on CPU
 * devices): each work-item adds DOT_CHUNK consecutive rows into its own
 * partial, with no local memory and no barrier. PoCL runs each barrier
 * region of a work-group as a loop of its own, and the tree above cost
 * three times this at 100k rows. `rows` bounds the last chunk. */
#ifndef DOT_CHUNK
#define DOT_CHUNK 8
#endif
__kernel void dot3_chunk(uint rows, __global const float4 *restrict a, __global const float4 *restrict b,
                         __global float4 *restrict partial) {
  uint g = get_global_id(0);
  float4 s = (float4)(0.0f);
  for (uint i = g * DOT_CHUNK, e = min(i + DOT_CHUNK, rows); i < e; ++i) s = fma(a[i], b[i], s);
  partial[g] = s;
}

/* Sum of the partials, per lane (four running sums: the chunked shape
 * leaves rows / 8 partials, and one chain of dependent adds over them
 * would be latency-bound). */
__attribute__((always_inline)) inline float4 sum_partials(uint groups, __global const float4 *restrict partial) {
  float4 s0 = (float4)(0.0f), s1 = s0, s2 = s0, s3 = s0;
  uint g = 0;
  for (; g + 4 <= groups; g += 4) s0 += partial[g], s1 += partial[g + 1], s2 += partial[g + 2], s3 += partial[g + 3];
  for (; g < groups; ++g) s0 += partial[g];
  return (s0 + s1) + (s2 + s3);
}

/* scal.rz = sum(partial) (r . z at the start). */
__kernel void cg_init(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) == 0) scal[0] = sum_partials(groups, partial);
}

/* alpha = rz / (p . A p); 0 where p . A p is 0 (that system has converged). */
__kernel void cg_alpha(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) != 0) return;
  float4 pq = sum_partials(groups, partial);
  scal[1] = select(scal[0] / pq, (float4)(0.0f), isequal(pq, (float4)(0.0f)));
}

/* beta = rz_new / rz_old; rz = rz_new. */
__kernel void cg_beta(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) != 0) return;
  float4 rz = sum_partials(groups, partial);
  scal[2] = select(rz / scal[0], (float4)(0.0f), isequal(scal[0], (float4)(0.0f)));
  scal[0] = rz;
}

/* x += alpha p; r -= alpha q. */
__kernel void cg_update_xr(uint rows, __global const float4 *restrict scal, __global const float4 *restrict p,
                           __global const float4 *restrict q, __global float4 *restrict x, __global float4 *restrict r) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  float4 alpha = scal[1];
  x[i] += alpha * p[i];
  r[i] -= alpha * q[i];
}

/* p = z + beta p. */
__kernel void cg_update_p(uint rows, __global const float4 *restrict scal, __global const float4 *restrict z,
                          __global float4 *restrict p) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  p[i] = z[i] + scal[2] * p[i];
}

/* z = D^-1 r (Jacobi preconditioner; dinv = 1 / diagonal, 0 for a zero diagonal). */
__kernel void precond_jacobi(uint rows, __global const float *restrict dinv, __global const float4 *restrict r,
                             __global float4 *restrict z) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  z[i] = dinv[i] * r[i];
}

/* One Jacobi sweep: x_new = x + D^-1 (b - A x). */
__kernel void jacobi_sweep(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                           __global const float *restrict vals, __global const float *restrict dinv,
                           __global const float4 *restrict b, __global const float4 *restrict x,
                           __global float4 *restrict x_new) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  x_new[i] = x[i] + dinv[i] * (b[i] - csr_row3(i, row_offsets, cols, vals, x));
}

/* Multigrid building blocks (host/amg.c, host/sparse.c), three systems in
 * the lanes. The first smoothing from x = 0 and the residual after it, in
 * one pass (a V-cycle's way down): x = wdinv b, r = b - A x, A x formed from
 * wdinv_j b_j as precond_jacobi stores x_j (the same floats). */
__kernel void jacobi0_residual3(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                                __global const float *restrict vals, __global const float *restrict wdinv,
                                __global const float4 *restrict b, __global float4 *restrict x,
                                __global float4 *restrict r) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  float4 s = (float4)(0.0f);
  for (uint k = row_offsets[i], e = row_offsets[i + 1]; k < e; ++k) {
    const uint j = cols[k];
    s += vals[k] * (wdinv[j] * b[j]);
  }
  x[i] = wdinv[i] * b[i];
  r[i] = b[i] - s;
}

/* x_out = x_in + A x_c (a prolongation added). */
__kernel void csr_spmv3_add(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                            __global const float *restrict vals, __global const float4 *restrict xc,
                            __global const float4 *restrict x_in, __global float4 *restrict x_out) {
  uint i = get_global_id(0);
  if (i >= rows) return;
  x_out[i] = x_in[i] + csr_row3(i, row_offsets, cols, vals, xc);
}

/* One right-hand side with the float4 machinery: a length-n vector is
 * n/4 float4s (the padding zero), dot3_partial's lane sums add up to the
 * dot product, and these reductions broadcast one scalar to every lane, so
 * cg_update_xr / cg_update_p apply it unchanged. */
__kernel void cg1_init(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) == 0) scal[0] = (float4)(dot(sum_partials(groups, partial), (float4)(1.0f)));
}

__kernel void cg1_alpha(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) != 0) return;
  float4 pq = (float4)(dot(sum_partials(groups, partial), (float4)(1.0f)));
  scal[1] = select(scal[0] / pq, (float4)(0.0f), isequal(pq, (float4)(0.0f)));
}

__kernel void cg1_beta(uint groups, __global const float4 *restrict partial, __global float4 *restrict scal) {
  if (get_global_id(0) != 0) return;
  float4 rz = (float4)(dot(sum_partials(groups, partial), (float4)(1.0f)));
  scal[2] = select(rz / scal[0], (float4)(0.0f), isequal(scal[0], (float4)(0.0f)));
  scal[0] = rz;
}

/* y = A x for one right-hand side, 4 rows per work-item in the lanes of
 * float4 (sliced ELL with slices of 4 rows: slice s has width[s] slots
 * from offset[s], slot k of its row l at offset[s] + 4 k + l, padded with
 * value 0 and column 0). PoCL does not vectorise csr_spmv1's row loop
 * across work-items; here the loads and FMAs are float4 and only the
 * gather of x is scalar. y has the rows rounded up to 4. */
__kernel void sell4_spmv1(uint slices, __global const uint *restrict offset, __global const uint *restrict width,
                          __global const uint4 *restrict cols, __global const float4 *restrict vals,
                          __global const float *restrict x, __global float4 *restrict y) {
  uint s = get_global_id(0);
  if (s >= slices) return;
  float4 acc = (float4)(0.0f);
  for (uint k = 0, o = offset[s] / 4, w = width[s]; k < w; ++k) {
    uint4 c = cols[o + k];
    acc = fma(vals[o + k], (float4)(x[c.x], x[c.y], x[c.z], x[c.w]), acc);
  }
  y[s] = acc;
}

/* The CPU shape of the one-rhs iteration (host/sparse.c): y = A x with
 * slices of 8 rows in float8 lanes (as sell4_spmv1, slot k of row l of
 * slice s at offset[s] + 8 k + l), and in the same pass partial[s] = the
 * x . y of those rows, its lanes to be added (cg1_alpha does). x and y
 * hold at least 8 x slices floats, the padding zero. */
__kernel void sell8_spmv1_dot(uint slices, __global const uint *restrict offset, __global const uint *restrict width,
                              __global const uint8 *restrict cols, __global const float8 *restrict vals,
                              __global const float *restrict x, __global float8 *restrict y,
                              __global float4 *restrict partial) {
  uint s = get_global_id(0);
  if (s >= slices) return;
  float8 acc = (float8)(0.0f);
  for (uint k = 0, o = offset[s] / 8, w = width[s]; k < w; ++k) {
    uint8 c = cols[o + k];
    acc = fma(vals[o + k], (float8)(x[c.s0], x[c.s1], x[c.s2], x[c.s3], x[c.s4], x[c.s5], x[c.s6], x[c.s7]), acc);
  }
  y[s] = acc;
  float8 d = acc * vload8(s, x);
  partial[s] = d.lo + d.hi;
}

/* The CPU shape's fused passes of the three-rhs CG (DOT_CHUNK rows per
 * work-item, a partial per work-item, as dot3_chunk): q = A p with the
 * partial p . q; and the finest level's last Jacobi sweep (a V-cycle's
 * output z) with the partial b . z, b being the CG residual r there. */
__kernel void csr_spmv3_dot(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                            __global const float *restrict vals, __global const float4 *restrict p,
                            __global float4 *restrict q, __global float4 *restrict partial) {
  uint g = get_global_id(0);
  float4 d = (float4)(0.0f);
  for (uint i = g * DOT_CHUNK, e = min(i + DOT_CHUNK, rows); i < e; ++i) {
    float4 qi = csr_row3(i, row_offsets, cols, vals, p);
    q[i] = qi;
    d = fma(p[i], qi, d);
  }
  partial[g] = d;
}

__kernel void jacobi_sweep_dot(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                               __global const float *restrict vals, __global const float *restrict dinv,
                               __global const float4 *restrict b, __global const float4 *restrict x,
                               __global float4 *restrict x_new, __global float4 *restrict partial) {
  uint g = get_global_id(0);
  float4 d = (float4)(0.0f);
  for (uint i = g * DOT_CHUNK, e = min(i + DOT_CHUNK, rows); i < e; ++i) {
    float4 z = x[i] + dinv[i] * (b[i] - csr_row3(i, row_offsets, cols, vals, x));
    x_new[i] = z;
    d = fma(b[i], z, d);
  }
  partial[g] = d;
}

/* x += alpha p; r -= alpha q; and the partial r . r of DOT_CHUNK rows per
 * work-item (as dot3_chunk): cg_update_xr and the dot after it in one
 * pass. */
__kernel void cg_update_xr_dot(uint rows, __global const float4 *restrict scal, __global const float4 *restrict p,
                               __global const float4 *restrict q, __global float4 *restrict x,
                               __global float4 *restrict r, __global float4 *restrict partial) {
  uint g = get_global_id(0);
  float4 alpha = scal[1], s = (float4)(0.0f);
  for (uint i = g * DOT_CHUNK, e = min(i + DOT_CHUNK, rows); i < e; ++i) {
    x[i] += alpha * p[i];
    float4 ri = r[i] - alpha * q[i];
    r[i] = ri;
    s = fma(ri, ri, s);
  }
  partial[g] = s;
}
