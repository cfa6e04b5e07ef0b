/* The 3-rhs solves' host passes in double, in blocks over the host
 * threads: initial and true residuals, x += d. The same bits for any
 * thread count (per-block sums added in block order). */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct resid_job {
  const df_csr *a;
  const double *b, *x, *w;
  const float *b4;
  int spmv, probe;
  double *ax, *sums;
  float *r4;
} resid_job;

static void resid_block(void *arg, size_t block) {
  const resid_job *j = arg;
  const df_csr *a = j->a;
  const double *b = j->b, *x = j->x, *w = j->w;
  const float *b4 = j->b4;
  double s[3] = {0, 0, 0}, sb[3] = {0, 0, 0};
  for (size_t r = block * DF_HOST_BLOCK, r1 = df_block_end(block, a->rows); r < r1; ++r) {
    double *y = j->ax + 3 * r;
    if (j->spmv) {
      double s0 = 0.0, s1 = 0.0, s2 = 0.0;
      for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k) {
        const double v = a->values[k], *xc = x + 3 * (size_t)a->col_indices[k];
        s0 += v * xc[0], s1 += v * xc[1], s2 += v * xc[2];
      }
      y[0] = s0, y[1] = s1, y[2] = s2;
    }
    const double wi = w ? w[r] : 1.0, *xr = j->probe ? x + 3 * r : NULL;
    for (int c = 0; c < 3; ++c) {
      const double bc = b ? b[3 * r + (size_t)c] : (double)b4[4 * r + (size_t)c], d = bc - y[c];
      s[c] += wi * d * d + (xr ? 0.0 * xr[c] : 0.0), sb[c] += wi * bc * bc; /* 0 x: NaN for a non-finite x */
      if (j->r4) j->r4[4 * r + (size_t)c] = (float)d;
    }
    if (j->r4) j->r4[4 * r + 3] = 0.0f;
  }
  for (int c = 0; c < 3; ++c) j->sums[6 * block + (size_t)c] = s[c], j->sums[6 * block + 3 + (size_t)c] = sb[c];
}

/* x += d (the float4 correction) in double, and last = x, by blocks */
typedef struct add_job {
  size_t rows;
  double *x, *last;
  const float *d;
} add_job;

static void add_block(void *arg, size_t block) {
  const add_job *j = arg;
  for (size_t i = block * DF_HOST_BLOCK, r1 = df_block_end(block, j->rows); i < r1; ++i)
    for (int c = 0; c < 3; ++c) {
      const double v = j->x[3 * i + c] + j->d[4 * i + c];
      j->x[3 * i + c] = v, j->last[3 * i + c] = v;
    }
}

/* One pass over the rows for three right-hand sides in double, on the
 * host (the 3-rhs solves' initial residuals and true-residual checks):
 * with spmv, ax = A x first (the arithmetic of df_ref_csr_mul, each sum in
 * the same order), else ax is given (A x of this x, kept from the last
 * solve); then r = b - ax (b from b, or from the float4 rows b4 when b is
 * NULL), rn[c] = sum_i w_i r_ic^2 (w NULL: 1), r as float4 rows into r4
 * and bn[c] = sum_i w_i b_ic^2 where those are not NULL. A non-finite b,
 * or with probe a non-finite x, shows as a non-finite rn (without spmv
 * and probe x is not read). The rows run in blocks over the host threads
 * (df_parallel_blocks), each block's sums in `sums` (6 per block, the
 * solver's scratch), added in block order: the same bits for any thread
 * count. */
void df_sp_residual3(const df_csr *a, const double *b, const float *b4, const double *x, const double *w, int spmv,
                      int probe, double *ax, double rn[3], float *r4, double *bn, double *sums) {
  const size_t blocks = df_block_count(a->rows);
  resid_job j = {a, b, x, w, b4, spmv, probe, ax, sums, r4};
  df_parallel_blocks(blocks, resid_block, &j);
  double s[6] = {0, 0, 0, 0, 0, 0};
  for (size_t k = 0; k < blocks; ++k)
    for (int c = 0; c < 6; ++c) s[c] += sums[6 * k + (size_t)c];
  for (int c = 0; c < 3; ++c) {
    rn[c] = s[c];
    if (bn) bn[c] = s[3 + c];
  }
}

/* The relative residual of rn (squared norms) over the stopping scale:
 * the worst of the three, NaN counting as worst. */
double df_sp_worst_of(const double rn[3], const double scale[3]) {
  double worst = 0;
  for (int c = 0; c < 3; ++c)
    if (!(sqrt(rn[c]) / scale[c] <= worst)) worst = sqrt(rn[c]) / scale[c];
  return worst;
}

void df_sp_to_float4(const double *src, float *dst, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) dst[4 * i + c] = (float)src[3 * i + c];
    dst[4 * i + 3] = 0.0f;
  }
}

void df_sp_add_correction(size_t rows, double *x, double *last, const float *d) {
  add_job j = {rows, x, last, d};
  df_parallel_blocks(df_block_count(rows), add_block, &j);
}
