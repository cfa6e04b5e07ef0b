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

__kernel void csr_spmv3(uint rows, __global const uint *restrict row_offsets, __global const uint *restrict cols,
                        __global const float *restrict vals, __global const float4 *restrict x,
                        __global float4 *restrict y) {
  uint r = get_global_id(0);
  if (r >= rows) return;
  float4 s = (float4)(0.0f);
  for (uint k = row_offsets[r], e = row_offsets[r + 1]; k < e; ++k) s += vals[k] * x[cols[k]];
  y[r] = s;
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
