/* Device-resident sparse matrices: upload once, multiply many times. */
#include "sparse.h"

#include <stdlib.h>
#include <string.h>

struct df_spmat {
  df_context *ctx;
  size_t rows, cols, nnz, ell_width;
  cl_mem b_offsets, b_cols, b_vals, b_ell_cols, b_ell_vals;
  cl_mem b_x, b_y; /* rows/cols x float4 scratch */
  cl_kernel k_csr1, k_csr3, k_ell3;
};

void df_ref_csr_mul(const df_csr *a, int nrhs, const double *x, double *y) {
  for (size_t r = 0; r < a->rows; ++r)
    for (int c = 0; c < nrhs; ++c) {
      double s = 0.0;
      for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k)
        s += a->values[k] * x[(size_t)nrhs * a->col_indices[k] + (size_t)c];
      y[(size_t)nrhs * r + (size_t)c] = s;
    }
}

void df_spmat_destroy(df_spmat *m) {
  if (!m) return;
  cl_mem bufs[] = {m->b_offsets, m->b_cols, m->b_vals, m->b_ell_cols, m->b_ell_vals, m->b_x, m->b_y};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i)
    if (bufs[i]) clReleaseMemObject(bufs[i]);
  cl_kernel ks[] = {m->k_csr1, m->k_csr3, m->k_ell3};
  for (size_t i = 0; i < 3; ++i)
    if (ks[i]) clReleaseKernel(ks[i]);
  free(m);
}

static cl_mem upload(df_spmat *m, size_t bytes, void *host, cl_int *rc) {
  if (*rc != CL_SUCCESS) return NULL;
  if (bytes == 0) host = NULL; /* an empty array: a small placeholder, nothing to copy */
  cl_mem_flags f = host ? CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR : CL_MEM_READ_WRITE;
  return clCreateBuffer(dfcl_context(m->ctx->cl), f, bytes ? bytes : 16, host, rc);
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
  m->rows = a->rows;
  m->cols = a->cols;
  m->nnz = nnz;
  for (size_t k = 0; k < nnz; ++k) vals[k] = (float)a->values[k];
  cl_int rc = CL_SUCCESS;
  m->b_offsets = upload(m, sizeof(uint32_t) * (a->rows + 1), a->row_offsets, &rc);
  m->b_cols = upload(m, sizeof(uint32_t) * nnz, a->col_indices, &rc);
  m->b_vals = upload(m, sizeof(float) * nnz, vals, &rc);
  size_t vec = (a->rows > a->cols ? a->rows : a->cols) * 16;
  m->b_x = upload(m, vec, NULL, &rc);
  m->b_y = upload(m, vec, NULL, &rc);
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
        m->b_ell_cols = upload(m, sizeof(uint32_t) * slots, ec, &rc);
        m->b_ell_vals = upload(m, sizeof(float) * slots, ev, &rc);
      }
      free(ec);
      free(ev);
    }
  }
  if (rc != CL_SUCCESS && !st) st = df_fail(ctx, DF_ERR_OPENCL, "df_spmat_create: clCreateBuffer: %s", dfcl_error_string(rc));
  if (!st) {
    const char *names[1] = {"sparse.cl"};
    char err[DF_ERROR_CAPACITY - 64];
    cl_program prog;
    rc = dfcl_program(ctx->cl, names, 1, "-cl-std=CL1.2", &prog, err, sizeof err);
    if (rc != CL_SUCCESS) {
      st = df_fail(ctx, rc == CL_BUILD_PROGRAM_FAILURE ? DF_ERR_KERNEL_BUILD : DF_ERR_OPENCL, "sparse: %s", err);
    } else {
      m->k_csr1 = clCreateKernel(prog, "csr_spmv1", &rc);
      if (rc == CL_SUCCESS) m->k_csr3 = clCreateKernel(prog, "csr_spmv3", &rc);
      if (rc == CL_SUCCESS) m->k_ell3 = clCreateKernel(prog, "ell_spmv3", &rc);
      if (rc != CL_SUCCESS) st = df_fail(ctx, DF_ERR_OPENCL, "sparse: clCreateKernel: %s", dfcl_error_string(rc));
    }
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
  cl_command_queue q = dfcl_queue(ctx->cl);
  cl_int rc;
  float *pad = NULL;
  if (nrhs == 1) {
    rc = clEnqueueWriteBuffer(q, m->b_x, CL_FALSE, 0, sizeof(float) * m->cols, x, 0, NULL, NULL);
  } else {
    pad = malloc(sizeof(float) * 4 * (m->rows > m->cols ? m->rows : m->cols));
    if (!pad) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_spmat_mul: out of memory");
    for (size_t i = 0; i < m->cols; ++i) {
      memcpy(pad + 4 * i, x + 3 * i, 12);
      pad[4 * i + 3] = 0.0f;
    }
    rc = clEnqueueWriteBuffer(q, m->b_x, CL_TRUE, 0, 16 * m->cols, pad, 0, NULL, NULL);
  }
  cl_uint rows = (cl_uint)m->rows, width = (cl_uint)m->ell_width;
  cl_kernel k = nrhs == 1 ? m->k_csr1 : layout == DF_SPARSE_CSR ? m->k_csr3 : m->k_ell3;
  cl_uint a = 0;
  rc |= clSetKernelArg(k, a++, sizeof rows, &rows);
  if (layout == DF_SPARSE_CSR) {
    rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_offsets);
    rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_cols);
    rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_vals);
  } else {
    rc |= clSetKernelArg(k, a++, sizeof width, &width);
    rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_ell_cols);
    rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_ell_vals);
  }
  rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_x);
  rc |= clSetKernelArg(k, a++, sizeof(cl_mem), &m->b_y);
  size_t global = m->rows;
  cl_event ev = NULL;
  if (rc == CL_SUCCESS) rc = clEnqueueNDRangeKernel(q, k, 1, NULL, &global, NULL, 0, NULL, &ev);
  if (rc == CL_SUCCESS) {
    if (nrhs == 1) rc = clEnqueueReadBuffer(q, m->b_y, CL_TRUE, 0, sizeof(float) * m->rows, y, 0, NULL, NULL);
    else rc = clEnqueueReadBuffer(q, m->b_y, CL_TRUE, 0, 16 * m->rows, pad, 0, NULL, NULL);
  }
  if (rc == CL_SUCCESS && nrhs == 3)
    for (size_t i = 0; i < m->rows; ++i) memcpy(y + 3 * i, pad + 4 * i, 12);
  if (rc == CL_SUCCESS && kernel_ms) *kernel_ms = dfcl_event_ms(ev);
  if (ev) clReleaseEvent(ev);
  free(pad);
  if (rc != CL_SUCCESS) return df_fail(ctx, DF_ERR_OPENCL, "df_spmat_mul: %s", dfcl_error_string(rc));
  return DF_OK;
}
