/* The multigrid preconditioner on the device: ref/amg.c's hierarchy
 * uploaded, and the V(1,1)-cycle as a sequence of kernels that repeats the
 * reference cycle's operations (docs/algorithms.md). */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static cl_int upload_csr(df_spmat *m, const df_ref_csr *a, cl_mem out[3]) {
  cl_int rc = CL_SUCCESS;
  size_t nnz = a->row_offsets[a->rows];
  float *v = malloc(sizeof(float) * (nnz ? nnz : 1));
  if (!v) return CL_OUT_OF_HOST_MEMORY;
  for (size_t k = 0; k < nnz; ++k) v[k] = (float)a->values[k];
  out[0] = df_sp_upload(m, sizeof(uint32_t) * (a->rows + 1), a->row_offsets, &rc);
  out[1] = df_sp_upload(m, sizeof(uint32_t) * (nnz ? nnz : 1), nnz ? (const void *)a->col_indices : (const void *)v, &rc);
  out[2] = df_sp_upload(m, sizeof(float) * (nnz ? nnz : 1), v, &rc);
  free(v);
  return rc;
}

/* The multigrid hierarchy of `a` (the matrix m holds), on the device. */
df_status df_sp_amg_setup(df_spmat *m, const df_csr *a) {
  if (m->amg) return DF_OK;
  df_status st = df_amg_build(m->ctx, a, &m->amg);
  if (st) return st;
  cl_int rc = CL_SUCCESS;
  for (int l = 0; l < m->amg->levels && rc == CL_SUCCESS; ++l) {
    const df_amg_level *L = &m->amg->lv[l];
    struct amg_dev *d = &m->dl[l];
    d->n = L->A.rows;
    if (l == 0) d->A[0] = m->b_offsets, d->A[1] = m->b_cols, d->A[2] = m->b_vals;
    else rc = upload_csr(m, &L->A, d->A);
    if (rc == CL_SUCCESS && l + 1 < m->amg->levels) rc = upload_csr(m, &L->P, d->P);
    if (rc == CL_SUCCESS && l + 1 < m->amg->levels) rc = upload_csr(m, &L->R, d->R);
    float *w = malloc(sizeof(float) * (d->n ? d->n : 1));
    if (!w) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
    for (size_t i = 0; i < d->n; ++i) w[i] = (float)L->wdinv[i];
    d->wdinv = df_sp_upload(m, sizeof(float) * (d->n ? d->n : 1), w, &rc);
    free(w);
    const size_t bytes = 16 * (d->n ? d->n : 1);
    if (l > 0) d->b = df_sp_upload(m, bytes, NULL, &rc), d->x = df_sp_upload(m, bytes, NULL, &rc);
    d->t = df_sp_upload(m, bytes, NULL, &rc), d->r = df_sp_upload(m, bytes, NULL, &rc);
  }
  if (rc == CL_SUCCESS) rc = upload_csr(m, &m->amg->coarse_inverse, m->c_inv);
  if (rc != CL_SUCCESS) return df_cl_fail(m->ctx, rc, "solve", "the multigrid upload");
  return DF_OK;
}

/* z = M^-1 r: one V(1,1)-cycle, the sequence of df_ref_amg_apply. With
 * dot non-NULL, in the chunked shape and with a level below the finest,
 * the finest level's last sweep also leaves the partials of r . z in
 * s_partial and *dot says how many; else *dot = 0 (the caller dots). */
cl_int df_sp_amg_cycle(df_spmat *m, dfcl_runtime *q, cl_mem *r0, cl_mem *z0, cl_uint *dot) {
  cl_int rc = CL_SUCCESS;
  const int L = m->amg->levels;
  if (dot) *dot = 0;
  for (int l = 0; l + 1 < L; ++l) { /* down: smooth from 0 and the residual (one pass), restrict */
    struct amg_dev *d = &m->dl[l], *c = &m->dl[l + 1];
    cl_mem *b = l ? &d->b : r0, *x = l ? &d->x : z0;
    cl_uint n = (cl_uint)d->n, nc = (cl_uint)c->n;
    DFCL_ARGS(m->k_j0r, &rc, DFCL_UINT(n), DFCL_MEM(d->A[0]), DFCL_MEM(d->A[1]), DFCL_MEM(d->A[2]), DFCL_MEM(d->wdinv), DFCL_MEM(*b), DFCL_MEM(*x), DFCL_MEM(d->r));
    if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_j0r, d->n, 0);
    DFCL_ARGS(m->k_csr3, &rc, DFCL_UINT(nc), DFCL_MEM(d->R[0]), DFCL_MEM(d->R[1]), DFCL_MEM(d->R[2]), DFCL_MEM(d->r), DFCL_MEM(c->b));
    if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_csr3, c->n, 0);
  }
  { /* the coarsest level, directly */
    struct amg_dev *d = &m->dl[L - 1];
    cl_uint n = (cl_uint)d->n;
    DFCL_ARGS(m->k_csr3, &rc, DFCL_UINT(n), DFCL_MEM(m->c_inv[0]), DFCL_MEM(m->c_inv[1]), DFCL_MEM(m->c_inv[2]), DFCL_MEM(*(L > 1 ? &d->b : r0)), DFCL_MEM(*(L > 1 ? &d->x : z0)));
    if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_csr3, d->n, 0);
  }
  for (int l = L - 2; l >= 0; --l) { /* up: prolong and add, smooth */
    struct amg_dev *d = &m->dl[l], *c = &m->dl[l + 1];
    cl_mem *b = l ? &d->b : r0, *x = l ? &d->x : z0;
    cl_uint n = (cl_uint)d->n;
    DFCL_ARGS(m->k_padd, &rc, DFCL_UINT(n), DFCL_MEM(d->P[0]), DFCL_MEM(d->P[1]), DFCL_MEM(d->P[2]), DFCL_MEM(c->x), DFCL_MEM(*x), DFCL_MEM(d->t));
    if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_padd, d->n, 0);
    if (l == 0 && dot && m->chunked) {
      DFCL_ARGS(m->k_jacdot, &rc, DFCL_UINT(n), DFCL_MEM(d->A[0]), DFCL_MEM(d->A[1]), DFCL_MEM(d->A[2]), DFCL_MEM(d->wdinv), DFCL_MEM(*b), DFCL_MEM(d->t), DFCL_MEM(*x), DFCL_MEM(m->s_partial));
      if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_jacdot, df_sp_chunks_of(m), 0);
      *dot = df_sp_chunks_of(m);
    } else {
      DFCL_ARGS(m->k_jacobi, &rc, DFCL_UINT(n), DFCL_MEM(d->A[0]), DFCL_MEM(d->A[1]), DFCL_MEM(d->A[2]), DFCL_MEM(d->wdinv), DFCL_MEM(*b), DFCL_MEM(d->t), DFCL_MEM(*x));
      if (rc == CL_SUCCESS) rc = df_sp_launch(q, m->k_jacobi, d->n, 0);
    }
  }
  return rc;
}

/* residual3's job: its arguments, and 6 sums per block (r . r, b . b) */

df_status df_spmat_amg_apply(df_spmat *m, const df_csr *a, const double *r, double *z) {
  df_status st = df_sp_solver_setup(m, a);
  if (!st) st = df_sp_amg_setup(m, a);
  if (st) return st;
  const size_t n = m->rows, padded = (n + DOT_WG - 1) / DOT_WG * DOT_WG;
  float *buf = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!buf) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "amg: out of memory");
  df_sp_to_float4(r, buf, n);
  dfcl_runtime *q = m->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(m->ctx->cl, m->s_z, 16 * n);
  if (rc == CL_SUCCESS) rc = df_sp_amg_cycle(m, q, &m->s_r, &m->s_z, NULL);
  dfcl_read(q, m->s_z, 1, 0, 16 * n, buf, &rc);
  for (size_t i = 0; i < n && rc == CL_SUCCESS; ++i)
    for (int c = 0; c < 3; ++c) z[3 * i + c] = buf[4 * i + c];
  free(buf);
  return rc == CL_SUCCESS ? DF_OK : df_cl_fail(m->ctx, rc, "amg", "the V-cycle");
}

int df_spmat_amg_levels(const df_spmat *m, size_t *sizes) {
  if (!m->amg) return 0;
  for (int l = 0; l < m->amg->levels && sizes; ++l) sizes[l] = m->amg->lv[l].A.rows;
  return m->amg->levels;
}
