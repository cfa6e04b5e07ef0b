/* One right-hand side, plain CG on a sliced-ELL copy of the matrix
 * (df_spmat_solve1): scalar problems such as harmonic weights, and the
 * like-for-like comparison with ViennaCL's CG. */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The sliced-ELL copy of the matrix for the one-rhs SpMV (built on the
 * first one-right-hand-side solve): slices of h = 8 rows in the chunked
 * shape (sell8_spmv1_dot), of 4 otherwise (sell4_spmv1). */
static df_status sell_setup(df_spmat *m, const df_csr *a) {
  if (m->sell_vals) return DF_OK;
  const size_t h = m->chunked ? 8 : 4, n = a->rows, S = (n + h - 1) / h;
  uint32_t *off = malloc(sizeof(uint32_t) * (S ? S : 1)), *wd = malloc(sizeof(uint32_t) * (S ? S : 1));
  size_t total = 0;
  if (!off || !wd) {
    free(off), free(wd);
    return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "solve1: out of memory");
  }
  for (size_t s = 0; s < S; ++s) {
    uint32_t w = 0;
    for (size_t l = 0; l < h && h * s + l < n; ++l) {
      uint32_t len = a->row_offsets[h * s + l + 1] - a->row_offsets[h * s + l];
      if (len > w) w = len;
    }
    off[s] = (uint32_t)(h * total), wd[s] = w, total += w;
  }
  uint32_t *cols = calloc(h * (total ? total : 1), sizeof(uint32_t));
  float *vals = calloc(h * (total ? total : 1), sizeof(float));
  if (!cols || !vals) {
    free(off), free(wd), free(cols), free(vals);
    return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "solve1: out of memory");
  }
  for (size_t s = 0; s < S; ++s)
    for (size_t l = 0; l < h && h * s + l < n; ++l) {
      const size_t r = h * s + l;
      for (uint32_t k = a->row_offsets[r], j = 0; k < a->row_offsets[r + 1]; ++k, ++j)
        cols[off[s] + h * j + l] = a->col_indices[k], vals[off[s] + h * j + l] = (float)a->values[k];
    }
  cl_int rc = CL_SUCCESS;
  m->sell_off = df_sp_upload(m, sizeof(uint32_t) * (S ? S : 1), off, &rc);
  m->sell_w = df_sp_upload(m, sizeof(uint32_t) * (S ? S : 1), wd, &rc);
  m->sell_cols = df_sp_upload(m, sizeof(uint32_t) * h * (total ? total : 1), cols, &rc);
  m->sell_vals = df_sp_upload(m, sizeof(float) * h * (total ? total : 1), vals, &rc);
  m->slices = S;
  free(off), free(wd), free(cols), free(vals);
  return rc == CL_SUCCESS ? DF_OK : df_cl_fail(m->ctx, rc, "solve1", "the sliced-ELL upload");
}

/* dot of the n/4-float4 vectors a and b into `reduce` (cg1_*). */
static cl_int dot1_then(df_spmat *m, dfcl_runtime *q, size_t n4, cl_mem *a, cl_mem *b, cl_kernel reduce) {
  cl_uint groups;
  cl_int rc = df_sp_dot_partials(m, q, n4, a, b, &groups);
  DFCL_ARGS(reduce, &rc, DFCL_UINT(groups), DFCL_MEM(m->s_partial), DFCL_MEM(m->s_scal));
  if (rc == CL_SUCCESS) rc = df_sp_launch(q, reduce, 1, 0);
  return rc;
}

df_status df_spmat_solve1(df_spmat *m, const df_csr *a, const double *b, double *x, const df_solve_options *o,
                          df_solve_report *rep) {
  if (!m || !a || !b || !x) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = m->ctx;
  df_solve_options opt = o ? *o : (df_solve_options){0};
  if (opt.method != DF_SOLVE_CG)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "solve1: only plain CG takes one right-hand side");
  if (m->rows != m->cols || a->rows != m->rows)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve1: needs the square matrix the solver was made from");
  if (opt.max_iterations <= 0) opt.max_iterations = DF_SOLVE_DEFAULT_MAX_ITERATIONS;
  if (!(opt.tolerance > 0)) opt.tolerance = DF_SOLVE_DEFAULT_TOLERANCE;
  if (opt.check_every <= 0) opt.check_every = DF_SOLVE_DEFAULT_CHECK_EVERY;
  if (m->rows == 0) {
    if (rep) *rep = (df_solve_report){.converged = 1};
    return DF_OK;
  }
  const size_t n = m->rows;
  for (size_t i = 0; i < n; ++i)
    if (!isfinite(b[i]) || !isfinite(x[i])) return df_fail(ctx, DF_ERR_NON_FINITE, "solve1: b or x[%zu] is not finite", i);
  df_status st = df_sp_solver_setup(m, a);
  if (!st) st = sell_setup(m, a);
  if (st) return st;
  /* n floats as n4 float4s; the solver's vectors hold rows float4s, padded */
  const size_t n4 = (n + 3) / 4, padded = (n + DOT_WG - 1) / DOT_WG * DOT_WG;
  double *r0 = malloc(sizeof(double) * (n ? n : 1)), *ax = malloc(sizeof(double) * (n ? n : 1));
  float *buf = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!r0 || !ax || !buf) {
    free(r0), free(ax), free(buf);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve1: out of memory");
  }
  double bn = 0;
  for (size_t i = 0; i < n; ++i) bn += b[i] * b[i];
  bn = bn > 0 ? sqrt(bn) : 1.0;
  dfcl_runtime *q = ctx->cl;
  cl_int rc = CL_SUCCESS;
  cl_uint rows4 = (cl_uint)n4;
  df_solve_report report = {0};
  int it = 0;
  double rel = 0, known = NAN;
  cl_float scal[12];
  for (int restart = 0; rc == CL_SUCCESS; ++restart) {
    /* r0 = b - A x in double; the device solves A d = r0 from d = 0 (as df_spmat_solve) */
    df_ref_csr_mul(DF_REF_CSR(a), 1, x, ax);
    double rn = 0;
    for (size_t i = 0; i < n; ++i) r0[i] = b[i] - ax[i], rn += r0[i] * r0[i];
    if (restart == 0 && opt.reduction > 0) bn = fmax(bn, opt.reduction * sqrt(rn) / opt.tolerance); /* as df_spmat_solve */
    if (restart > 0 && sqrt(rn) / bn <= opt.tolerance) {
      known = sqrt(rn) / bn;
      break;
    }
    if (restart > 0) ++report.restarts;
    if (restart > DF_CG_MAX_RESTARTS || it >= opt.max_iterations) {
      known = sqrt(rn) / bn;
      break;
    }
    memset(buf, 0, sizeof(float) * 4 * padded);
    for (size_t i = 0; i < n; ++i) buf[i] = (float)r0[i];
    /* r and p = r0 (the padding zero, as dot3_partial needs); q's padding
       is zero from solver_setup and csr_spmv1 only writes its n floats */
    dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
    dfcl_copy(q, m->s_r, m->s_p, 0, 0, 16 * padded, &rc);
    memset(buf, 0, sizeof(float) * n);
    dfcl_write(q, m->b_x, 1, 0, 16 * n, buf, &rc);
    if (rc == CL_SUCCESS) rc = dot1_then(m, q, n4, &m->s_r, &m->s_r, m->k_init1);
    for (int first = 1; rc == CL_SUCCESS; ++it, first = 0) {
      if (it % opt.check_every == 0 || it == opt.max_iterations || first) {
        dfcl_read(q, m->s_scal, 1, 0, sizeof scal, scal, &rc);
        rel = sqrt(fmax((double)scal[0], 0.0)) / bn;
        if (rel <= opt.tolerance || it == opt.max_iterations) break;
      }
      cl_uint slices = (cl_uint)m->slices;
      if (m->chunked) { /* q = A p with p . q, then x, r with r . r: two passes, each with its dot */
        cl_uint chunks = (cl_uint)((n4 + DOT_CHUNK - 1) / DOT_CHUNK);
        DFCL_ARGS(m->k_sell, &rc, DFCL_UINT(slices), DFCL_MEM(m->sell_off), DFCL_MEM(m->sell_w), DFCL_MEM(m->sell_cols), DFCL_MEM(m->sell_vals), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->s_partial));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_sell, m->slices, 0);
        DFCL_ARGS(m->k_alpha1, &rc, DFCL_UINT(slices), DFCL_MEM(m->s_partial), DFCL_MEM(m->s_scal));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_alpha1, 1, 0);
        DFCL_ARGS(m->k_xrdot, &rc, DFCL_UINT(rows4), DFCL_MEM(m->s_scal), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->b_x), DFCL_MEM(m->s_r), DFCL_MEM(m->s_partial));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_xrdot, chunks, 0);
        DFCL_ARGS(m->k_beta1, &rc, DFCL_UINT(chunks), DFCL_MEM(m->s_partial), DFCL_MEM(m->s_scal));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_beta1, 1, 0);
      } else {
        DFCL_ARGS(m->k_sell, &rc, DFCL_UINT(slices), DFCL_MEM(m->sell_off), DFCL_MEM(m->sell_w), DFCL_MEM(m->sell_cols), DFCL_MEM(m->sell_vals), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_sell, m->slices, 0);
        if (rc == CL_SUCCESS) rc = dot1_then(m, q, n4, &m->s_p, &m->s_q, m->k_alpha1);
        DFCL_ARGS(m->k_xr, &rc, DFCL_UINT(rows4), DFCL_MEM(m->s_scal), DFCL_MEM(m->s_p), DFCL_MEM(m->s_q), DFCL_MEM(m->b_x), DFCL_MEM(m->s_r));
        if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_xr, n4, 0);
        if (rc == CL_SUCCESS) rc = dot1_then(m, q, n4, &m->s_r, &m->s_r, m->k_beta1);
      }
      DFCL_ARGS(m->k_p, &rc, DFCL_UINT(rows4), DFCL_MEM(m->s_scal), DFCL_MEM(m->s_r), DFCL_MEM(m->s_p));
      if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_p, n4, 0);
    }
    dfcl_read(q, m->b_x, 1, 0, sizeof(float) * n, buf, &rc);
    for (size_t i = 0; i < n && rc == CL_SUCCESS; ++i) x[i] += buf[i]; /* the correction, in double */
  }
  free(r0), free(ax), free(buf);
  if (rc != CL_SUCCESS) return df_cl_fail(ctx, rc, "solve1", "an iteration");
  report.iterations = it, report.recurrence_residual = rel, report.true_residual = known;
  report.converged = known <= opt.tolerance;
  if (rep) *rep = report;
  if (!report.converged)
    return df_fail(ctx, DF_ERR_NOT_CONVERGED, "solve1: true relative residual %.3g after %d iterations is above %.3g",
                   known, it, opt.tolerance);
  return DF_OK;
}
