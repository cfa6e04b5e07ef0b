/* The iterative solvers' device state and building blocks: the solver
 * kernels, dot products in the device's reduction shape, and the
 * recurrence residual read back. */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ solves */


df_status df_sp_solver_setup(df_spmat *m, const df_csr *a) {
  if (m->s_scal) return DF_OK;
  df_context *ctx = m->ctx;
  size_t n = m->rows, groups = (n + DOT_WG - 1) / DOT_WG;
  float *dinv = malloc(sizeof(float) * (n ? n : 1));
  if (!dinv) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  for (size_t r = 0; r < n; ++r) {
    double d = 0;
    for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k)
      if (a->col_indices[k] == r) d = a->values[k];
    dinv[r] = d != 0 ? (float)(1.0 / d) : 0.0f;
  }
  cl_int rc = CL_SUCCESS;
  /* vectors padded to whole dot3 work-groups, the padding zero (see dot3_partial) */
  size_t padded = groups * DOT_WG;
  cl_mem *vecs[] = {&m->s_b, &m->s_r, &m->s_z, &m->s_p, &m->s_q, &m->s_x2, &m->s_zero};
  float *zeros = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!zeros) {
    free(dinv);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  }
  for (size_t i = 0; i < sizeof vecs / sizeof vecs[0]; ++i) {
    *vecs[i] = df_sp_upload(m, 16 * padded, NULL, &rc);
    if (rc == CL_SUCCESS && padded)
      dfcl_write(ctx->cl, *vecs[i], 1, 0, 16 * padded, zeros, &rc);
  }
  free(zeros);
  m->s_dinv = df_sp_upload(m, sizeof(float) * n, dinv, &rc);
  /* partials: one per work-group, or per chunk of rows (of the padded
     vectors, which also bounds the one-rhs SpMV's slices of 8 rows) */
  m->s_partial = df_sp_upload(m, 16 * (m->chunked ? (groups * DOT_WG + DOT_CHUNK - 1) / DOT_CHUNK : groups), NULL, &rc);
  m->s_scal = df_sp_upload(m, 16 * 3, NULL, &rc);
  m->s_scal2 = df_sp_upload(m, 16 * 3, NULL, &rc);
  free(dinv);
  if (rc != CL_SUCCESS) return df_cl_fail(ctx, rc, "solve", "clCreateBuffer");
  const char *names[1] = {"sparse.cl"};
  char err[DF_CL_ERR_CAPACITY];
  struct {
    cl_kernel *k;
    const char *name;
  } ks[] = {{&m->k_dot, "dot3_partial"}, {&m->k_init, "cg_init"},      {&m->k_alpha, "cg_alpha"},
            {&m->k_beta, "cg_beta"},     {&m->k_xr, "cg_update_xr"},   {&m->k_p, "cg_update_p"},
            {&m->k_pre, "precond_jacobi"}, {&m->k_jacobi, "jacobi_sweep"},
            {&m->k_padd, "csr_spmv3_add"}, {&m->k_init1, "cg1_init"}, {&m->k_alpha1, "cg1_alpha"},
            {&m->k_beta1, "cg1_beta"}, {&m->k_sell, m->chunked ? "sell8_spmv1_dot" : "sell4_spmv1"},
            {&m->k_dotc, "dot3_chunk"}, {&m->k_xrdot, "cg_update_xr_dot"}, {&m->k_spmvdot, "csr_spmv3_dot"},
            {&m->k_jacdot, "jacobi_sweep_dot"}, {&m->k_j0r, "jacobi0_residual3"}};
  enum { KERNELS = sizeof ks / sizeof ks[0] };
  const char *kernels[KERNELS];
  cl_kernel *slots[KERNELS];
  for (size_t i = 0; i < KERNELS; ++i) kernels[i] = ks[i].name, slots[i] = ks[i].k;
  rc = dfcl_kernels(ctx->cl, names, 1, "-cl-std=CL1.2", kernels, KERNELS, slots, err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(ctx, rc, "solve", err);
  return DF_OK;
}


/* At least one work-item (or group): the solver's kernels guard their rows,
 * and a reduction over no partials still writes its scalars. */
cl_int df_sp_launch(dfcl_runtime *q, cl_kernel k, size_t global, size_t local) {
  if (global == 0) global = local ? local : 1;
  cl_int rc = CL_SUCCESS;
  dfcl_launch(q, k, global, local, NULL, &rc);
  return rc;
}

/* The partial sums of a . b over `rows` float4s into s_partial, in the
 * shape m->chunked picks; *count = how many partials. */
cl_int df_sp_dot_partials(df_spmat *m, dfcl_runtime *q, size_t rows, cl_mem *a, cl_mem *b, cl_uint *count) {
  cl_int rc = CL_SUCCESS;
  cl_uint n = (cl_uint)rows;
  cl_kernel k = m->chunked ? m->k_dotc : m->k_dot;
  *count = (cl_uint)(m->chunked ? (rows + DOT_CHUNK - 1) / DOT_CHUNK : (rows + DOT_WG - 1) / DOT_WG);
  DFCL_ARGS(k, &rc, DFCL_UINT(n), DFCL_MEM(*a), DFCL_MEM(*b), DFCL_MEM(m->s_partial));
  if (rc == CL_SUCCESS) rc = m->chunked ? df_sp_launch(q, k, *count, 0) : df_sp_launch(q, k, rows, DOT_WG);
  return rc;
}

/* `reduce` (init / alpha / beta) of the `count` partials in s_partial
 * into `target` (the CG scalars, or s_scal2 for a residual norm). */
cl_int df_sp_reduce_into(df_spmat *m, dfcl_runtime *q, cl_uint count, cl_kernel reduce, cl_mem *target) {
  cl_int rc = CL_SUCCESS;
  DFCL_ARGS(reduce, &rc, DFCL_UINT(count), DFCL_MEM(m->s_partial), DFCL_MEM(*target));
  if (rc == CL_SUCCESS) rc = df_sp_launch(q, reduce, 1, 0);
  return rc;
}

/* dot3 of a and b into the partials, then reduce_into. */
cl_int df_sp_dot_into(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce, cl_mem *target) {
  cl_uint groups;
  cl_int rc = df_sp_dot_partials(m, q, m->rows, a, b, &groups);
  if (rc == CL_SUCCESS) rc = df_sp_reduce_into(m, q, groups, reduce, target);
  return rc;
}

/* The chunked shape's partial count for the solver's rows (a fused
 * kernel's launch size). */
cl_uint df_sp_chunks_of(const df_spmat *m) { return (cl_uint)((m->rows + DOT_CHUNK - 1) / DOT_CHUNK); }

cl_int df_sp_dot_then(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce) {
  return df_sp_dot_into(m, q, a, b, reduce, &m->s_scal);
}

/* The recurrence's relative residual: max over the three systems of
 * sqrt(scal[c]) / bnorm[c], scal read from scal_buf. A blocking read. */
cl_int df_sp_read_scal(dfcl_runtime *q, cl_mem scal_buf, const double bnorm[3], double *rel) {
  cl_float scal[12] = {0};
  cl_int rc = CL_SUCCESS;
  dfcl_read(q, scal_buf, 1, 0, sizeof scal, scal, &rc);
  *rel = 0;
  for (int c = 0; c < 3; ++c) *rel = fmax(*rel, sqrt(fmax((double)scal[c], 0.0)) / bnorm[c]);
  return rc;
}

/* read_scal of s_scal (r . z, as the last beta reduction left it) or,
 * with own_dot, of a dot r . r of its own into s_scal2. */
cl_int df_sp_read_residual(df_spmat *m, dfcl_runtime *q, int own_dot, const double bnorm[3], double *rel) {
  cl_int rc = own_dot ? df_sp_dot_into(m, q, &m->s_r, &m->s_r, m->k_init, &m->s_scal2) : CL_SUCCESS;
  if (rc == CL_SUCCESS) rc = df_sp_read_scal(q, own_dot ? m->s_scal2 : m->s_scal, bnorm, rel);
  return rc;
}

/* Uploads a CSR matrix in float: offsets, columns, values. */
