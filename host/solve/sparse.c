/* Device-resident sparse matrices: upload once, multiply many times. */
#include "solve/sparse.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

struct df_spmat {
  df_context *ctx;
  size_t rows, cols, nnz, ell_width;
  cl_mem b_offsets, b_cols, b_vals, b_ell_cols, b_ell_vals;
  cl_mem b_x, b_y; /* rows/cols x float4 scratch */
  float *staging;  /* max(rows, cols) x float4, host side of the 3-rhs products */
  cl_kernel k_csr1, k_csr3, k_ell3;
  /* solver state (square matrices; created on the first solve) */
  cl_mem s_b, s_r, s_z, s_p, s_q, s_x2, s_dinv, s_partial, s_scal;
  cl_mem s_zero; /* padded float4 zeros, written once: a solve's d = 0 is a device copy */
  cl_kernel k_dot, k_init, k_alpha, k_beta, k_xr, k_p, k_pre, k_jacobi, k_padd;
  cl_kernel k_init1, k_alpha1, k_beta1; /* one right-hand side (df_spmat_solve1) */
  cl_kernel k_sell; /* its SpMV: sliced ELL, a slice (8 rows chunked, else 4) per work-item */
  cl_mem sell_off, sell_w, sell_cols, sell_vals;
  size_t slices;
  /* the kernel shape of the reductions: chunked (CPUs: a work-item sums
     DOT_CHUNK rows, no barriers) or work-groups of DOT_WG (a tree in local
     memory); DF_SPARSE_KERNEL=chunks|groups overrides the device's choice */
  int chunked;
  cl_kernel k_dotc, k_xrdot; /* dot3_chunk, cg_update_xr_dot */
  cl_kernel k_spmvdot, k_jacdot; /* csr_spmv3_dot, jacobi_sweep_dot: the chunked shape's fused passes */
  cl_kernel k_j0r;               /* jacobi0_residual3: a V-cycle's first smoothing and residual */
  /* multigrid (built on the first DF_SOLVE_PCG_AMG solve) */
  df_amg *amg;
  struct amg_dev {
    size_t n;
    cl_mem A[3], P[3], R[3]; /* offsets, columns, values; level 0's A is the matrix's own */
    cl_mem wdinv, b, x, t, r;
  } dl[DF_AMG_MAX_LEVELS];
  cl_mem c_inv[3];
  cl_mem s_scal2;
  /* the last x a 3-rhs solve returned and A x, in double (its final
     residual check computes it): a warm-started solve from that same x
     (ARAP's next global step) takes its initial residual from here
     instead of another host SpMV; have_last says whether they match (and
     that x was finite) */
  double *last_x, *last_ax;
  int have_last;
  /* a 3-rhs solve's host staging, kept between solves: the float4
     vectors (rows padded to DOT_WG, the padding zero: only the first rows
     x float4 are ever written) */
  float *h_buf;
  double *h_sums; /* residual3's per-block sums */
};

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
static cl_mem upload(df_spmat *m, size_t bytes, const void *host, cl_int *rc) {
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
  if (rc != CL_SUCCESS) return df_fail(ctx, DF_ERR_OPENCL, "df_spmat_mul: %s", dfcl_error_string(rc));
  return DF_OK;
}

/* ------------------------------------------------------------------ solves */

#define DOT_WG 64
#define DOT_CHUNK 8 /* kernels/sparse.cl */

static df_status solver_setup(df_spmat *m, const df_csr *a) {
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
    *vecs[i] = upload(m, 16 * padded, NULL, &rc);
    if (rc == CL_SUCCESS && padded)
      dfcl_write(ctx->cl, *vecs[i], 1, 0, 16 * padded, zeros, &rc);
  }
  free(zeros);
  m->s_dinv = upload(m, sizeof(float) * n, dinv, &rc);
  /* partials: one per work-group, or per chunk of rows (of the padded
     vectors, which also bounds the one-rhs SpMV's slices of 8 rows) */
  m->s_partial = upload(m, 16 * (m->chunked ? (groups * DOT_WG + DOT_CHUNK - 1) / DOT_CHUNK : groups), NULL, &rc);
  m->s_scal = upload(m, 16 * 3, NULL, &rc);
  m->s_scal2 = upload(m, 16 * 3, NULL, &rc);
  free(dinv);
  if (rc != CL_SUCCESS) return df_fail(ctx, DF_ERR_OPENCL, "solve: clCreateBuffer: %s", dfcl_error_string(rc));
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

/* The solver kernels' arguments: a cl_uint count, then buffers, all given
 * by address; set through cl/ on the enclosing `rc`. */
#define ARGS(k, ...)                                                                                     \
  do {                                                                                                   \
    const void *v_[] = {__VA_ARGS__};                                                                    \
    dfcl_arg a_[sizeof v_ / sizeof v_[0]];                                                               \
    for (size_t i_ = 0; i_ < sizeof v_ / sizeof v_[0]; ++i_)                                             \
      a_[i_] = (dfcl_arg){i_ == 0 ? sizeof(cl_uint) : sizeof(cl_mem), v_[i_]};                           \
    dfcl_set_args((k), a_, (unsigned)(sizeof v_ / sizeof v_[0]), &rc);                                   \
  } while (0)

/* At least one work-item (or group): the solver's kernels guard their rows,
 * and a reduction over no partials still writes its scalars. */
static cl_int launch(dfcl_runtime *q, cl_kernel k, size_t global, size_t local) {
  if (global == 0) global = local ? local : 1;
  cl_int rc = CL_SUCCESS;
  dfcl_launch(q, k, global, local, NULL, &rc);
  return rc;
}

/* The partial sums of a . b over `rows` float4s into s_partial, in the
 * shape m->chunked picks; *count = how many partials. */
static cl_int dot_partials(df_spmat *m, dfcl_runtime *q, size_t rows, cl_mem *a, cl_mem *b, cl_uint *count) {
  cl_int rc = CL_SUCCESS;
  cl_uint n = (cl_uint)rows;
  cl_kernel k = m->chunked ? m->k_dotc : m->k_dot;
  *count = (cl_uint)(m->chunked ? (rows + DOT_CHUNK - 1) / DOT_CHUNK : (rows + DOT_WG - 1) / DOT_WG);
  ARGS(k, &n, a, b, &m->s_partial);
  if (rc == CL_SUCCESS) rc = m->chunked ? launch(q, k, *count, 0) : launch(q, k, rows, DOT_WG);
  return rc;
}

/* `reduce` (init / alpha / beta) of the `count` partials in s_partial
 * into `target` (the CG scalars, or s_scal2 for a residual norm). */
static cl_int reduce_into(df_spmat *m, dfcl_runtime *q, cl_uint count, cl_kernel reduce, cl_mem *target) {
  cl_int rc = CL_SUCCESS;
  ARGS(reduce, &count, &m->s_partial, target);
  if (rc == CL_SUCCESS) rc = launch(q, reduce, 1, 0);
  return rc;
}

/* dot3 of a and b into the partials, then reduce_into. */
static cl_int dot_into(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce, cl_mem *target) {
  cl_uint groups;
  cl_int rc = dot_partials(m, q, m->rows, a, b, &groups);
  if (rc == CL_SUCCESS) rc = reduce_into(m, q, groups, reduce, target);
  return rc;
}

/* The chunked shape's partial count for the solver's rows (a fused
 * kernel's launch size). */
static cl_uint chunks_of(const df_spmat *m) { return (cl_uint)((m->rows + DOT_CHUNK - 1) / DOT_CHUNK); }

static cl_int dot_then(df_spmat *m, dfcl_runtime *q, cl_mem *a, cl_mem *b, cl_kernel reduce) {
  return dot_into(m, q, a, b, reduce, &m->s_scal);
}

/* The recurrence's relative residual: max over the three systems of
 * sqrt(scal[c]) / bnorm[c], scal read from scal_buf. A blocking read. */
static cl_int read_scal(dfcl_runtime *q, cl_mem scal_buf, const double bnorm[3], double *rel) {
  cl_float scal[12] = {0};
  cl_int rc = CL_SUCCESS;
  dfcl_read(q, scal_buf, 1, 0, sizeof scal, scal, &rc);
  *rel = 0;
  for (int c = 0; c < 3; ++c) *rel = fmax(*rel, sqrt(fmax((double)scal[c], 0.0)) / bnorm[c]);
  return rc;
}

/* read_scal of s_scal (r . z, as the last beta reduction left it) or,
 * with own_dot, of a dot r . r of its own into s_scal2. */
static cl_int read_residual(df_spmat *m, dfcl_runtime *q, int own_dot, const double bnorm[3], double *rel) {
  cl_int rc = own_dot ? dot_into(m, q, &m->s_r, &m->s_r, m->k_init, &m->s_scal2) : CL_SUCCESS;
  if (rc == CL_SUCCESS) rc = read_scal(q, own_dot ? m->s_scal2 : m->s_scal, bnorm, rel);
  return rc;
}

/* Uploads a CSR matrix in float: offsets, columns, values. */
static cl_int upload_csr(df_spmat *m, const df_ref_csr *a, cl_mem out[3]) {
  cl_int rc = CL_SUCCESS;
  size_t nnz = a->row_offsets[a->rows];
  float *v = malloc(sizeof(float) * (nnz ? nnz : 1));
  if (!v) return CL_OUT_OF_HOST_MEMORY;
  for (size_t k = 0; k < nnz; ++k) v[k] = (float)a->values[k];
  out[0] = upload(m, sizeof(uint32_t) * (a->rows + 1), a->row_offsets, &rc);
  out[1] = upload(m, sizeof(uint32_t) * (nnz ? nnz : 1), nnz ? (const void *)a->col_indices : (const void *)v, &rc);
  out[2] = upload(m, sizeof(float) * (nnz ? nnz : 1), v, &rc);
  free(v);
  return rc;
}

/* The multigrid hierarchy of `a` (the matrix m holds), on the device. */
static df_status amg_setup(df_spmat *m, const df_csr *a) {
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
    d->wdinv = upload(m, sizeof(float) * (d->n ? d->n : 1), w, &rc);
    free(w);
    const size_t bytes = 16 * (d->n ? d->n : 1);
    if (l > 0) d->b = upload(m, bytes, NULL, &rc), d->x = upload(m, bytes, NULL, &rc);
    d->t = upload(m, bytes, NULL, &rc), d->r = upload(m, bytes, NULL, &rc);
  }
  if (rc == CL_SUCCESS) rc = upload_csr(m, &m->amg->coarse_inverse, m->c_inv);
  if (rc != CL_SUCCESS) return df_fail(m->ctx, DF_ERR_OPENCL, "solve: multigrid upload: %s", dfcl_error_string(rc));
  return DF_OK;
}

/* z = M^-1 r: one V(1,1)-cycle, the sequence of df_ref_amg_apply. With
 * dot non-NULL, in the chunked shape and with a level below the finest,
 * the finest level's last sweep also leaves the partials of r . z in
 * s_partial and *dot says how many; else *dot = 0 (the caller dots). */
static cl_int amg_cycle(df_spmat *m, dfcl_runtime *q, cl_mem *r0, cl_mem *z0, cl_uint *dot) {
  cl_int rc = CL_SUCCESS;
  const int L = m->amg->levels;
  if (dot) *dot = 0;
  for (int l = 0; l + 1 < L; ++l) { /* down: smooth from 0 and the residual (one pass), restrict */
    struct amg_dev *d = &m->dl[l], *c = &m->dl[l + 1];
    cl_mem *b = l ? &d->b : r0, *x = l ? &d->x : z0;
    cl_uint n = (cl_uint)d->n, nc = (cl_uint)c->n;
    ARGS(m->k_j0r, &n, &d->A[0], &d->A[1], &d->A[2], &d->wdinv, b, x, &d->r);
    if (rc == CL_SUCCESS) rc = launch(q, m->k_j0r, d->n, 0);
    ARGS(m->k_csr3, &nc, &d->R[0], &d->R[1], &d->R[2], &d->r, &c->b);
    if (rc == CL_SUCCESS) rc = launch(q, m->k_csr3, c->n, 0);
  }
  { /* the coarsest level, directly */
    struct amg_dev *d = &m->dl[L - 1];
    cl_uint n = (cl_uint)d->n;
    ARGS(m->k_csr3, &n, &m->c_inv[0], &m->c_inv[1], &m->c_inv[2], L > 1 ? &d->b : r0, L > 1 ? &d->x : z0);
    if (rc == CL_SUCCESS) rc = launch(q, m->k_csr3, d->n, 0);
  }
  for (int l = L - 2; l >= 0; --l) { /* up: prolong and add, smooth */
    struct amg_dev *d = &m->dl[l], *c = &m->dl[l + 1];
    cl_mem *b = l ? &d->b : r0, *x = l ? &d->x : z0;
    cl_uint n = (cl_uint)d->n;
    ARGS(m->k_padd, &n, &d->P[0], &d->P[1], &d->P[2], &c->x, x, &d->t);
    if (rc == CL_SUCCESS) rc = launch(q, m->k_padd, d->n, 0);
    if (l == 0 && dot && m->chunked) {
      ARGS(m->k_jacdot, &n, &d->A[0], &d->A[1], &d->A[2], &d->wdinv, b, &d->t, x, &m->s_partial);
      if (rc == CL_SUCCESS) rc = launch(q, m->k_jacdot, chunks_of(m), 0);
      *dot = chunks_of(m);
    } else {
      ARGS(m->k_jacobi, &n, &d->A[0], &d->A[1], &d->A[2], &d->wdinv, b, &d->t, x);
      if (rc == CL_SUCCESS) rc = launch(q, m->k_jacobi, d->n, 0);
    }
  }
  return rc;
}

/* residual3's job: its arguments, and 6 sums per block (r . r, b . b) */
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
static void residual3(const df_csr *a, const double *b, const float *b4, const double *x, const double *w, int spmv,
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
static double worst_of(const double rn[3], const double scale[3]) {
  double worst = 0;
  for (int c = 0; c < 3; ++c)
    if (!(sqrt(rn[c]) / scale[c] <= worst)) worst = sqrt(rn[c]) / scale[c];
  return worst;
}

static void to_float4(const double *src, float *dst, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) dst[4 * i + c] = (float)src[3 * i + c];
    dst[4 * i + 3] = 0.0f;
  }
}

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
  m->sell_off = upload(m, sizeof(uint32_t) * (S ? S : 1), off, &rc);
  m->sell_w = upload(m, sizeof(uint32_t) * (S ? S : 1), wd, &rc);
  m->sell_cols = upload(m, sizeof(uint32_t) * h * (total ? total : 1), cols, &rc);
  m->sell_vals = upload(m, sizeof(float) * h * (total ? total : 1), vals, &rc);
  m->slices = S;
  free(off), free(wd), free(cols), free(vals);
  return rc == CL_SUCCESS ? DF_OK : df_fail(m->ctx, DF_ERR_OPENCL, "solve1: %s", dfcl_error_string(rc));
}

/* dot of the n/4-float4 vectors a and b into `reduce` (cg1_*). */
static cl_int dot1_then(df_spmat *m, dfcl_runtime *q, size_t n4, cl_mem *a, cl_mem *b, cl_kernel reduce) {
  cl_uint groups;
  cl_int rc = dot_partials(m, q, n4, a, b, &groups);
  ARGS(reduce, &groups, &m->s_partial, &m->s_scal);
  if (rc == CL_SUCCESS) rc = launch(q, reduce, 1, 0);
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
  df_status st = solver_setup(m, a);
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
    if (restart > 4 || it >= opt.max_iterations) {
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
        ARGS(m->k_sell, &slices, &m->sell_off, &m->sell_w, &m->sell_cols, &m->sell_vals, &m->s_p, &m->s_q, &m->s_partial);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_sell, m->slices, 0);
        ARGS(m->k_alpha1, &slices, &m->s_partial, &m->s_scal);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_alpha1, 1, 0);
        ARGS(m->k_xrdot, &rows4, &m->s_scal, &m->s_p, &m->s_q, &m->b_x, &m->s_r, &m->s_partial);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_xrdot, chunks, 0);
        ARGS(m->k_beta1, &chunks, &m->s_partial, &m->s_scal);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_beta1, 1, 0);
      } else {
        ARGS(m->k_sell, &slices, &m->sell_off, &m->sell_w, &m->sell_cols, &m->sell_vals, &m->s_p, &m->s_q);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_sell, m->slices, 0);
        if (rc == CL_SUCCESS) rc = dot1_then(m, q, n4, &m->s_p, &m->s_q, m->k_alpha1);
        ARGS(m->k_xr, &rows4, &m->s_scal, &m->s_p, &m->s_q, &m->b_x, &m->s_r);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_xr, n4, 0);
        if (rc == CL_SUCCESS) rc = dot1_then(m, q, n4, &m->s_r, &m->s_r, m->k_beta1);
      }
      ARGS(m->k_p, &rows4, &m->s_scal, &m->s_r, &m->s_p);
      if (rc == CL_SUCCESS) rc = launch(q, m->k_p, n4, 0);
    }
    dfcl_read(q, m->b_x, 1, 0, sizeof(float) * n, buf, &rc);
    for (size_t i = 0; i < n && rc == CL_SUCCESS; ++i) x[i] += buf[i]; /* the correction, in double */
  }
  free(r0), free(ax), free(buf);
  if (rc != CL_SUCCESS) return df_fail(ctx, DF_ERR_OPENCL, "solve1: %s", dfcl_error_string(rc));
  report.iterations = it, report.recurrence_residual = rel, report.true_residual = known;
  report.converged = known <= opt.tolerance;
  if (rep) *rep = report;
  if (!report.converged)
    return df_fail(ctx, DF_ERR_NOT_CONVERGED, "solve1: true relative residual %.3g after %d iterations is above %.3g",
                   known, it, opt.tolerance);
  return DF_OK;
}

df_status df_spmat_amg_apply(df_spmat *m, const df_csr *a, const double *r, double *z) {
  df_status st = solver_setup(m, a);
  if (!st) st = amg_setup(m, a);
  if (st) return st;
  const size_t n = m->rows, padded = (n + DOT_WG - 1) / DOT_WG * DOT_WG;
  float *buf = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!buf) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "amg: out of memory");
  to_float4(r, buf, n);
  dfcl_runtime *q = m->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(m->ctx->cl, m->s_z, 16 * n);
  if (rc == CL_SUCCESS) rc = amg_cycle(m, q, &m->s_r, &m->s_z, NULL);
  dfcl_read(q, m->s_z, 1, 0, 16 * n, buf, &rc);
  for (size_t i = 0; i < n && rc == CL_SUCCESS; ++i)
    for (int c = 0; c < 3; ++c) z[3 * i + c] = buf[4 * i + c];
  free(buf);
  return rc == CL_SUCCESS ? DF_OK : df_fail(m->ctx, DF_ERR_OPENCL, "amg: %s", dfcl_error_string(rc));
}

int df_spmat_amg_levels(const df_spmat *m, size_t *sizes) {
  if (!m->amg) return 0;
  for (int l = 0; l < m->amg->levels && sizes; ++l) sizes[l] = m->amg->lv[l].A.rows;
  return m->amg->levels;
}

/* df_spmat_solve and df_spmat_solve_b4: b is b, or the float4 rows b4
 * when b is NULL (Jacobi, which iterates on b itself, takes a double copy) */
static df_status solve3(df_spmat *m, const df_csr *a, const double *b, const float *b4, double *x,
                        const df_solve_options *o, df_solve_report *rep) {
  if (!m || !a || !(b || b4) || !x) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = m->ctx;
  if (m->rows != m->cols || a->rows != m->rows)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: needs the square matrix the solver was made from");
  df_solve_options opt = o ? *o : (df_solve_options){0};
  if (opt.max_iterations <= 0) opt.max_iterations = DF_SOLVE_DEFAULT_MAX_ITERATIONS;
  if (!(opt.tolerance > 0)) opt.tolerance = DF_SOLVE_DEFAULT_TOLERANCE;
  if (opt.check_every <= 0) opt.check_every = DF_SOLVE_DEFAULT_CHECK_EVERY;
  if (opt.method != DF_SOLVE_CG && opt.method != DF_SOLVE_PCG_JACOBI && opt.method != DF_SOLVE_JACOBI &&
      opt.method != DF_SOLVE_PCG_AMG)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: unknown method %d", (int)opt.method);
  size_t n = m->rows;
  df_solve_report report = {0};
  if (n == 0) { /* every vertex a handle: nothing to solve, and nothing to enqueue */
    if (rep) *rep = (df_solve_report){.converged = 1};
    return DF_OK;
  }
  /* host staging padded like the device vectors, and written whole:
   * Oclgrind 21.10 forgets that the rest of a buffer was initialised when
   * only part of it is written */
  size_t padded = (n + DOT_WG - 1) / DOT_WG * DOT_WG;
  if (!m->h_buf) m->h_buf = calloc(4 * (padded ? padded : 1), sizeof(float));
  if (!m->last_x) m->last_x = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!m->last_ax) m->last_ax = malloc(sizeof(double) * 3 * (n ? n : 1));
  if (!m->h_sums) m->h_sums = malloc(sizeof(double) * 6 * (df_block_count(n) + 1));
  if (!m->h_buf || !m->last_x || !m->last_ax || !m->h_sums) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  double *ax = m->last_ax; /* A x of the current x, when it is computed */
  float *buf = m->h_buf;
  /* PCG measures residuals in the D^-1 norm (sparse.h) */
  double *w = NULL;
  if (opt.method == DF_SOLVE_PCG_JACOBI) {
    w = malloc(sizeof(double) * (n ? n : 1));
    if (!w) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
    for (size_t i = 0; i < n; ++i) {
      double d = 0;
      for (uint32_t k = a->row_offsets[i]; k < a->row_offsets[i + 1]; ++k)
        if (a->col_indices[k] == i) d = a->values[k];
      w[i] = d != 0 ? (double)(float)(1.0 / d) : 0.0; /* the device's float D^-1 */
    }
  }
  /* r0 = b - A x in double (the warm start may already be close), as
     float4 for the device, with |b| and |r0| (weighted for Jacobi-PCG), in
     one pass; A x kept from the last solve when x is its answer */
  int cached = m->have_last && (opt.x_from_last || !memcmp(m->last_x, x, sizeof(double) * 3 * n));
  if (cached && opt.x_from_last && df_context_check_enabled(ctx) && memcmp(m->last_x, x, sizeof(double) * 3 * n))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "solve: x_from_last is set but x is not the last solve's answer");
  m->have_last = 0; /* x changes from here */
  double bnorm[3], r0n[3];
  residual3(a, b, b4, x, w, !cached, !cached, ax, r0n, buf, bnorm, m->h_sums); /* a reused x was probed when it was returned */
  if (!isfinite(r0n[0] + r0n[1] + r0n[2] + bnorm[0] + bnorm[1] + bnorm[2]))
    for (size_t i = 0; i < 3 * n; ++i) /* name the first non-finite input (the sums may only overflow) */
      if (!isfinite(b ? b[i] : b4[4 * (i / 3) + i % 3]) || !isfinite(x[i])) {
        free(w);
        return df_fail(ctx, DF_ERR_NON_FINITE, "solve: %s[%zu][%zu] is not finite", isfinite(x[i]) ? "b" : "x", i / 3, i % 3);
      }
  for (int c = 0; c < 3; ++c) {
    bnorm[c] = bnorm[c] > 0 ? sqrt(bnorm[c]) : 1.0;
    if (opt.reduction > 0) /* the stopping scale: |r| <= max(tol |b|, reduction |r0|) */
      bnorm[c] = fmax(bnorm[c], opt.reduction * sqrt(r0n[c]) / opt.tolerance);
  }
  double start_rel = worst_of(r0n, bnorm); /* the relative residual a CG run starts from, in double */
  df_status st = solver_setup(m, a);
  if (!st && opt.method == DF_SOLVE_PCG_AMG) st = amg_setup(m, a);
  if (st) {
    free(w);
    return st;
  }
  dfcl_runtime *q = ctx->cl;
  cl_int rc = CL_SUCCESS;
  cl_uint rows = (cl_uint)n;
  dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
  if (rc == CL_SUCCESS && opt.method == DF_SOLVE_JACOBI) { /* Jacobi iterates on x itself, from b; CG needs only r0 */
    to_float4(x, buf, n);
    dfcl_write(q, m->s_x2, 1, 0, 16 * padded, buf, &rc);
    dfcl_copy(q, m->s_x2, m->b_x, 0, 0, 16 * n, &rc);
    to_float4(b, buf, n);
    dfcl_write(q, m->s_b, 1, 0, 16 * padded, buf, &rc);
  }
  /* CG solves for the correction d (A d = r0, d from 0 on the device) and
     adds it to x in double on the host: mixed-precision iterative
     refinement, so float limits each solve's accuracy relative to its own
     r0, not to |b| (a warm start close to the answer is not stuck at
     float's floor) */
  /* d = 0: copied from zeros written at setup (Oclgrind 21.10 does not
     count clEnqueueFillBuffer as initialising; a copy it follows) */
  if (rc == CL_SUCCESS && opt.method != DF_SOLVE_JACOBI)
    dfcl_copy(q, m->s_zero, m->b_x, 0, 0, 16 * n, &rc);
  const int pre = opt.method == DF_SOLVE_PCG_JACOBI, amg = opt.method == DF_SOLVE_PCG_AMG;
  cl_mem *z = pre || amg ? &m->s_z : &m->s_r; /* plain CG: z is r */
  int it = 0;
  double rel = 0, known_true = NAN;
  if (opt.method == DF_SOLVE_JACOBI) {
    cl_mem *cur = &m->b_x, *nxt = &m->s_x2;
    for (; rc == CL_SUCCESS && it <= opt.max_iterations; ++it) {
      if (it % opt.check_every == 0 || it == opt.max_iterations) {
        dfcl_read(q, *cur, 1, 0, 16 * n, buf, &rc);
        for (size_t i = 0; i < n; ++i)
          for (int c = 0; c < 3; ++c) x[3 * i + c] = buf[4 * i + c];
        rel = df_ref_relative_residual(DF_REF_CSR(a), b, x);
        if (rel <= opt.tolerance || it == opt.max_iterations) break;
      }
      ARGS(m->k_jacobi, &rows, &m->b_offsets, &m->b_cols, &m->b_vals, &m->s_dinv, &m->s_b, cur, nxt);
      if (rc == CL_SUCCESS) rc = launch(q, m->k_jacobi, n, 0);
      cl_mem *t = cur;
      cur = nxt;
      nxt = t;
    }
  } else {
    /* CG with residual replacement: float's recurrence residual drifts from
     * the true one, so when the recurrence says "converged" the true
     * residual is computed in double; above the tolerance, CG restarts from
     * the current x with r = b - A x from double (at most 4 restarts). */
    for (int restart = 0;; ++restart) {
      /* the residual from the recurrence's r . z: |r|^2 for CG, |r|^2 in
         the D^-1 norm for Jacobi PCG; with multigrid r . z is the M^-1
         norm, so |r|^2 is a dot of its own, taken as soon as r is updated:
         a solve that is done then skips the V-cycle that would follow (ARAP's
         steps, 1-2 iterations each, ran 2.8 V-cycles for 1.8 iterations) */
      int done = 0;
      cl_uint fused = 0; /* partials a fused kernel left in s_partial (the chunked shape), 0: none */
      if (amg) { /* r0's residual is known here, in double */
        rel = start_rel;
        done = rel <= opt.tolerance;
      }
      if (!done && pre) {
        ARGS(m->k_pre, &rows, &m->s_dinv, &m->s_r, &m->s_z);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_pre, n, 0);
      } else if (!done && amg && rc == CL_SUCCESS)
        rc = amg_cycle(m, q, &m->s_r, &m->s_z, &fused);
      if (!done && rc == CL_SUCCESS) dfcl_copy(q, *z, m->s_p, 0, 0, 16 * padded, &rc);
      if (!done && rc == CL_SUCCESS)
        rc = fused ? reduce_into(m, q, fused, m->k_init, &m->s_scal) : dot_then(m, q, &m->s_r, z, m->k_init);
      for (int first = 1; !done && rc == CL_SUCCESS; ++it, first = 0) {
        if (!amg && (it % opt.check_every == 0 || it == opt.max_iterations || first)) {
          rc = read_residual(m, q, 0, bnorm, &rel);
          if (rel <= opt.tolerance || it == opt.max_iterations) break;
        }
        /* q = A p; alpha = rz / p.q; x += alpha p; r -= alpha q; z = M^-1 r; beta; p = z + beta p.
           The chunked shape fuses each dot into the pass before it (p . q into
           the SpMV, r . r into the update, r . z into the V-cycle's last sweep) */
        if (m->chunked) {
          ARGS(m->k_spmvdot, &rows, &m->b_offsets, &m->b_cols, &m->b_vals, &m->s_p, &m->s_q, &m->s_partial);
          if (rc == CL_SUCCESS) rc = launch(q, m->k_spmvdot, chunks_of(m), 0);
          if (rc == CL_SUCCESS) rc = reduce_into(m, q, chunks_of(m), m->k_alpha, &m->s_scal);
        } else {
          ARGS(m->k_csr3, &rows, &m->b_offsets, &m->b_cols, &m->b_vals, &m->s_p, &m->s_q);
          if (rc == CL_SUCCESS) rc = launch(q, m->k_csr3, n, 0);
          if (rc == CL_SUCCESS) rc = dot_then(m, q, &m->s_p, &m->s_q, m->k_alpha);
        }
        const int check = amg && ((it + 1) % opt.check_every == 0 || it + 1 == opt.max_iterations);
        fused = 0;
        if (m->chunked && (check || !(pre || amg))) { /* r . r: the residual check's, or plain CG's r . z */
          ARGS(m->k_xrdot, &rows, &m->s_scal, &m->s_p, &m->s_q, &m->b_x, &m->s_r, &m->s_partial);
          if (rc == CL_SUCCESS) rc = launch(q, m->k_xrdot, chunks_of(m), 0);
          fused = chunks_of(m);
        } else {
          ARGS(m->k_xr, &rows, &m->s_scal, &m->s_p, &m->s_q, &m->b_x, &m->s_r);
          if (rc == CL_SUCCESS) rc = launch(q, m->k_xr, n, 0);
        }
        if (check && rc == CL_SUCCESS) {
          rc = fused ? reduce_into(m, q, fused, m->k_init, &m->s_scal2) : dot_into(m, q, &m->s_r, &m->s_r, m->k_init, &m->s_scal2);
          if (rc == CL_SUCCESS) rc = read_scal(q, m->s_scal2, bnorm, &rel);
          if (rel <= opt.tolerance || it + 1 == opt.max_iterations) {
            ++it;
            break;
          }
          fused = 0;
        }
        if (pre) {
          ARGS(m->k_pre, &rows, &m->s_dinv, &m->s_r, &m->s_z);
          if (rc == CL_SUCCESS) rc = launch(q, m->k_pre, n, 0);
        } else if (amg && rc == CL_SUCCESS)
          rc = amg_cycle(m, q, &m->s_r, &m->s_z, &fused);
        if (rc == CL_SUCCESS) rc = fused ? reduce_into(m, q, fused, m->k_beta, &m->s_scal) : dot_then(m, q, &m->s_r, z, m->k_beta);
        ARGS(m->k_p, &rows, &m->s_scal, z, &m->s_p);
        if (rc == CL_SUCCESS) rc = launch(q, m->k_p, n, 0);
      }
      dfcl_read(q, m->b_x, 1, 0, 16 * n, buf, &rc);
      if (rc != CL_SUCCESS) break;
      add_job aj = {n, x, m->last_x, buf}; /* x += d in double; last_x follows x */
      df_parallel_blocks(df_block_count(n), add_block, &aj);
      if (it >= opt.max_iterations || restart == 4) break;
      /* the true residual in double, and r0 for a restart as float4 */
      double rn[3];
      residual3(a, b, b4, x, w, 1, 1, ax, rn, buf, NULL, m->h_sums);
      const double worst = worst_of(rn, bnorm);
      if (worst <= opt.tolerance) {
        known_true = worst; /* the true residual of this x, in double: no need to compute it again */
        break;
      }
      start_rel = worst;
      ++report.restarts;
      dfcl_write(q, m->s_r, 1, 0, 16 * padded, buf, &rc);
      dfcl_copy(q, m->s_zero, m->b_x, 0, 0, 16 * n, &rc);
      if (rc != CL_SUCCESS) break;
    }
  }
  if (rc != CL_SUCCESS) {
    free(w);
    return df_fail(ctx, DF_ERR_OPENCL, "solve: %s", dfcl_error_string(rc));
  }
  report.iterations = it;
  report.recurrence_residual = rel;
  if (isnan(known_true)) { /* |b - A x| over the stopping scale, in double */
    double rn[3];
    residual3(a, b, b4, x, w, 1, 1, ax, rn, NULL, NULL, m->h_sums);
    known_true = worst_of(rn, bnorm);
  }
  report.true_residual = known_true;
  if (opt.method == DF_SOLVE_JACOBI) memcpy(m->last_x, x, sizeof(double) * 3 * n); /* CG's add pass keeps it */
  m->have_last = isfinite(known_true); /* ax is A x of this x, and x was finite */
  free(w);
  report.converged = report.true_residual <= opt.tolerance;
  if (rep) *rep = report;
  if (!report.converged)
    return df_fail(ctx, DF_ERR_NOT_CONVERGED,
                   "solve: true relative residual %.3g after %d iterations is above the tolerance %.3g (recurrence "
                   "estimate %.3g)",
                   report.true_residual, it, opt.tolerance, rel);
  return DF_OK;
}

df_status df_spmat_solve(df_spmat *m, const df_csr *a, const double *b, double *x, const df_solve_options *o,
                         df_solve_report *rep) {
  return b ? solve3(m, a, b, NULL, x, o, rep) : DF_ERR_INVALID_ARGUMENT;
}

df_status df_spmat_solve_b4(df_spmat *m, const df_csr *a, const float *b4, double *x, const df_solve_options *o,
                            df_solve_report *rep) {
  if (!m || !a || !b4 || !x) return DF_ERR_INVALID_ARGUMENT;
  if (!(o && o->method == DF_SOLVE_JACOBI)) return solve3(m, a, NULL, b4, x, o, rep);
  double *b = malloc(sizeof(double) * 3 * (m->rows ? m->rows : 1)); /* Jacobi iterates on b itself */
  if (!b) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "solve: out of memory");
  for (size_t i = 0; i < 3 * m->rows; ++i) b[i] = b4[4 * (i / 3) + i % 3];
  df_status st = solve3(m, a, b, NULL, x, o, rep);
  free(b);
  return st;
}
