/* Device-resident sparse matrices: upload once (CSR, and ELL on request),
 * multiply many times (kernels/sparse.cl). */
#include "solve/spmat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void df_spmat_destroy(df_spmat *m) {
  if (!m) return;
  cl_mem *bufs[] = {&m->b_offsets, &m->b_cols, &m->b_vals, &m->b_ell_cols, &m->b_ell_vals, &m->b_x,
                    &m->b_y,       &m->s_b,    &m->s_r,    &m->s_z,        &m->s_p,        &m->s_q,
                    &m->s_x2,      &m->s_dinv, &m->s_partial, &m->s_scal,  &m->s_zero,     &m->s_scal2,
                    &m->c_inv[0],  &m->c_inv[1], &m->c_inv[2], &m->sell_off, &m->sell_w,   &m->sell_cols,
                    &m->sell_vals};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  free(m->staging), free(m->last_x), free(m->last_ax), free(m->h_buf), free(m->h_sums);
  for (int l = 0; l < DF_AMG_MAX_LEVELS; ++l) {
    struct amg_dev *d = &m->dl[l];
    cl_mem *b2[] = {&d->A[0], &d->A[1], &d->A[2], &d->P[0], &d->P[1], &d->P[2], &d->R[0],
                    &d->R[1], &d->R[2], &d->wdinv, &d->b,   &d->x,    &d->t,    &d->r};
    for (size_t i = 0; i < sizeof b2 / sizeof b2[0]; ++i)
      if (!(l == 0 && i < 3)) dfcl_mem_release(b2[i]); /* level 0's A is the matrix's own buffers */
  }
  df_amg_destroy(m->amg);
  cl_kernel *ks[] = {&m->k_csr1,  &m->k_csr3,   &m->k_ell3,  &m->k_dot,  &m->k_init,  &m->k_alpha,   &m->k_beta,
                     &m->k_xr,    &m->k_p,      &m->k_pre,   &m->k_jacobi, &m->k_padd, &m->k_init1,  &m->k_alpha1,
                     &m->k_beta1, &m->k_sell,   &m->k_dotc,  &m->k_xrdot, &m->k_spmvdot, &m->k_jacdot, &m->k_j0r};
  for (size_t i = 0; i < sizeof ks / sizeof ks[0]; ++i) dfcl_kernel_release(ks[i]);
  free(m);
}

/* Read-only copies of host data; read-write device scratch otherwise. */
cl_mem df_sp_upload(df_spmat *m, size_t bytes, const void *host, cl_int *rc) {
  return dfcl_buffer(m->ctx->cl, host ? CL_MEM_READ_ONLY : CL_MEM_READ_WRITE, bytes, host, rc);
}

df_status df_spmat_create(df_context *ctx, const df_csr *a, int ell, df_spmat **out) {
  if (!ctx || !a || !out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_spmat_create: NULL argument");
  *out = NULL;
  if (ctx->backend != DF_BACKEND_OPENCL)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_spmat_create: needs an OpenCL context");
  if (a->rows > UINT32_MAX - 1 || a->cols > UINT32_MAX - 1)
    return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "df_spmat_create: %zu x %zu is too large", a->rows, a->cols);
  size_t nnz = a->row_offsets[a->rows];
  for (size_t k = 0; k < nnz; ++k)
    if (a->col_indices[k] >= a->cols)
      return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_spmat_create: entry %zu: column %u is not below cols %zu", k,
                     a->col_indices[k], a->cols);
  df_spmat *m = calloc(1, sizeof *m);
  float *vals = malloc(sizeof(float) * (nnz ? nnz : 1));
  if (!m || !vals) {
    free(m);
    free(vals);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_spmat_create: out of memory");
  }
  m->ctx = ctx;
  m->chunked = df_use_cpu_kernel(ctx, DF_SHAPE_SPARSE, "groups");
  m->rows = a->rows;
  m->cols = a->cols;
  m->nnz = nnz;
  for (size_t k = 0; k < nnz; ++k) vals[k] = (float)a->values[k];
  cl_int rc = CL_SUCCESS;
  m->b_offsets = df_sp_upload(m, sizeof(uint32_t) * (a->rows + 1), a->row_offsets, &rc);
  m->b_cols = df_sp_upload(m, sizeof(uint32_t) * nnz, a->col_indices, &rc);
  m->b_vals = df_sp_upload(m, sizeof(float) * nnz, vals, &rc);
  size_t vec = (a->rows > a->cols ? a->rows : a->cols) * 16;
  m->b_x = df_sp_upload(m, vec, NULL, &rc);
  m->b_y = df_sp_upload(m, vec, NULL, &rc);
  free(vals);
  df_status st = DF_OK;
  if (rc == CL_SUCCESS && ell) {
    size_t width = 0;
    for (size_t r = 0; r < a->rows; ++r)
      if (a->row_offsets[r + 1] - a->row_offsets[r] > width) width = a->row_offsets[r + 1] - a->row_offsets[r];
    size_t slots;
    if (!df_mul_ok(width, a->rows, &slots) || slots > UINT32_MAX) {
      st = df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "df_spmat_create: ELL of %zu rows x width %zu is too large", a->rows, width);
    } else {
      uint32_t *ec = malloc(sizeof(uint32_t) * (slots ? slots : 1));
      float *ev = malloc(sizeof(float) * (slots ? slots : 1));
      if (!ec || !ev) {
        st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_spmat_create: out of memory for the ELL copy");
      } else {
        for (size_t r = 0; r < a->rows; ++r)
          for (size_t k = 0; k < width; ++k) {
            uint32_t i = a->row_offsets[r] + (uint32_t)k;
            int real = i < a->row_offsets[r + 1];
            ec[k * a->rows + r] = real ? a->col_indices[i] : (uint32_t)(r < a->cols ? r : 0);
            ev[k * a->rows + r] = real ? (float)a->values[i] : 0.0f;
          }
        m->ell_width = width;
        m->b_ell_cols = df_sp_upload(m, sizeof(uint32_t) * slots, ec, &rc);
        m->b_ell_vals = df_sp_upload(m, sizeof(float) * slots, ev, &rc);
      }
      free(ec);
      free(ev);
    }
  }
  if (rc != CL_SUCCESS && !st) st = df_cl_fail(ctx, rc, "df_spmat_create", "clCreateBuffer");
  if (!st) {
    const char *names[1] = {"sparse.cl"};
    const char *kernels[] = {"csr_spmv1", "csr_spmv3", "ell_spmv3"};
    cl_kernel *slots[] = {&m->k_csr1, &m->k_csr3, &m->k_ell3};
    char err[DF_CL_ERR_CAPACITY];
    rc = dfcl_kernels(ctx->cl, names, 1, "-cl-std=CL1.2", kernels, 3, slots, err, sizeof err);
    if (rc != CL_SUCCESS) st = df_cl_fail_err(ctx, rc, "sparse", err);
  }
  if (st) {
    df_spmat_destroy(m);
    return st;
  }
  *out = m;
  return DF_OK;
}

df_status df_spmat_mul(df_spmat *m, df_sparse_layout layout, int nrhs, const float *x, float *y, double *kernel_ms) {
  if (!m || !x || !y) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = m->ctx;
  if (!(nrhs == 1 && layout == DF_SPARSE_CSR) && !(nrhs == 3 && (layout == DF_SPARSE_CSR || layout == DF_SPARSE_ELL)))
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_spmat_mul: layout %d with %d right-hand sides", (int)layout, nrhs);
  if (layout == DF_SPARSE_ELL && !m->b_ell_cols)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_spmat_mul: the matrix was created without ELL");
  if (m->rows == 0) return DF_OK;
  dfcl_runtime *q = ctx->cl;
  cl_int rc = CL_SUCCESS;
  float *pad = m->staging;
  if (nrhs == 1) {
    dfcl_write(q, m->b_x, 0, 0, sizeof(float) * m->cols, x, &rc);
  } else {
    if (!pad && !(pad = m->staging = malloc(sizeof(float) * 4 * (m->rows > m->cols ? m->rows : m->cols))))
      return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_spmat_mul: out of memory");
    for (size_t i = 0; i < m->cols; ++i) {
      memcpy(pad + 4 * i, x + 3 * i, 12);
      pad[4 * i + 3] = 0.0f;
    }
    dfcl_write(q, m->b_x, 1, 0, 16 * m->cols, pad, &rc);
  }
  cl_kernel k = nrhs == 1 ? m->k_csr1 : layout == DF_SPARSE_CSR ? m->k_csr3 : m->k_ell3;
  if (layout == DF_SPARSE_CSR)
    DFCL_ARGS(k, &rc, DFCL_UINT(m->rows), DFCL_MEM(m->b_offsets), DFCL_MEM(m->b_cols), DFCL_MEM(m->b_vals),
              DFCL_MEM(m->b_x), DFCL_MEM(m->b_y));
  else
    DFCL_ARGS(k, &rc, DFCL_UINT(m->rows), DFCL_UINT(m->ell_width), DFCL_MEM(m->b_ell_cols), DFCL_MEM(m->b_ell_vals),
              DFCL_MEM(m->b_x), DFCL_MEM(m->b_y));
  cl_event ev = NULL;
  dfcl_launch(q, k, m->rows, 0, &ev, &rc);
  if (rc == CL_SUCCESS) {
    if (nrhs == 1) dfcl_read(q, m->b_y, 1, 0, sizeof(float) * m->rows, y, &rc);
    else dfcl_read(q, m->b_y, 1, 0, 16 * m->rows, pad, &rc);
  }
  if (rc == CL_SUCCESS && nrhs == 3)
    for (size_t i = 0; i < m->rows; ++i) memcpy(y + 3 * i, pad + 4 * i, 12);
  if (rc == CL_SUCCESS && kernel_ms) *kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(ctx, rc, "df_spmat_mul", "the product");
  return DF_OK;
}
