/* As-rigid-as-possible surface modelling (Sorkine & Alexa 2007) with the
 * spokes or spokes-and-rims energy (Chao et al. 2010): local step and
 * right-hand side as kernels (kernels/arap.cl), global step by warm-started
 * CG on the cotan Laplacian with the fixed vertices eliminated
 * (host/sparse.c); the reference backend runs host/ref/arap.c and the CG
 * of host/ref/sparse.c in double. */
#include "core/internal.h"
#include "ref/arap.h"
#include "edit/editing.h"
#include "solve/spmat.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_arap {
  df_context *ctx;
  df_arap_options opt;
  size_t n, nt;
  double *rest;
  df_csr L;
  uint32_t *ring_offsets, *ring_cols, *tris, *vt_offsets, *vt;
  double *ring_w, *tw;
  df_arap_data data;
  uint32_t *component; /* component id per vertex */
  /* handles */
  df_constraints con;
  df_csr Lff;
  df_spmat *sp;
  /* state */
  double *x, *R, *b, *bf, *xf, *energies;
  double *energy_sums; /* one per block of DF_HOST_BLOCK vertices */
  double weight_sum;   /* sum of |w| over the energy's terms (the rounding floor's scale) */
  int energy_count;
  df_arap_info info;
  /* OpenCL */
  cl_mem c_rest, c_cur, c_ring_off, c_ring_cols, c_ring_w, c_fixed, c_R, c_b, c_vt_off, c_vt, c_tris, c_tw;
  cl_mem c_free; /* the free vertices (the rhs kernel's rows) */
  cl_mem c_lo, c_E; /* x - (float)x per vertex; each vertex's energy (the local kernel's) */
  float *ev;        /* c_E read back */
  cl_kernel k_local, k_rhs;
  int lanes;                    /* the local step with 8 vertices per work-item (CPU devices) */
  cl_uint fixed_arg; /* the rhs kernel's argument index of the fixed flags */
  int xf_valid;      /* xf holds the free rows of x (they change only in the global step) */
  float *staging; /* 12 n floats */
};

/* ------------------------------------------------------------ setup */

static df_status oom(df_arap *a, const char *what) {
  return df_fail(a->ctx, DF_ERR_OUT_OF_MEMORY, "df_arap: out of memory for %s", what);
}

/* Ring CSR (off-diagonals of L, w = -L_ij) and the triangle tables. */
static df_status build_tables(df_arap *a, const df_mesh *m) {
  const size_t n = a->n;
  a->ring_offsets = calloc(n + 1, sizeof(uint32_t));
  size_t nnz = a->L.row_offsets[n];
  a->ring_cols = malloc(sizeof(uint32_t) * (nnz ? nnz : 1));
  a->ring_w = malloc(sizeof(double) * (nnz ? nnz : 1));
  if (!a->ring_offsets || !a->ring_cols || !a->ring_w) return oom(a, "the rings");
  size_t k = 0;
  for (size_t i = 0; i < n; ++i) {
    for (uint32_t q = a->L.row_offsets[i]; q < a->L.row_offsets[i + 1]; ++q)
      if (a->L.col_indices[q] != i) a->ring_cols[k] = a->L.col_indices[q], a->ring_w[k] = -a->L.values[q], ++k;
    a->ring_offsets[i + 1] = (uint32_t)k;
  }
  /* triangles with three distinct corners, their half-cotangents (the
   * same clamped values the Laplacian summed), and vertex -> triangles */
  a->tris = malloc(sizeof(uint32_t) * 3 * (m->face_count ? m->face_count : 1));
  a->tw = malloc(sizeof(double) * 3 * (m->face_count ? m->face_count : 1));
  a->vt_offsets = calloc(n + 1, sizeof(uint32_t));
  if (!a->tris || !a->tw || !a->vt_offsets) return oom(a, "the triangles");
  size_t nt = 0;
  for (size_t f = 0; f < m->face_count; ++f) {
    const uint32_t *t = m->face_indices + 3 * f;
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    for (int c = 0; c < 3; ++c) {
      const float *p = m->positions + 3 * (size_t)t[c], *q = m->positions + 3 * (size_t)t[(c + 1) % 3],
                  *r = m->positions + 3 * (size_t)t[(c + 2) % 3];
      double u[3], v[3];
      for (int k2 = 0; k2 < 3; ++k2) u[k2] = (double)q[k2] - p[k2], v[k2] = (double)r[k2] - p[k2];
      double cx = u[1] * v[2] - u[2] * v[1], cy = u[2] * v[0] - u[0] * v[2], cz = u[0] * v[1] - u[1] * v[0];
      double s = sqrt(cx * cx + cy * cy + cz * cz), co = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
      double cot = s * DF_COT_MAX > fabs(co) ? co / s : (co >= 0 ? DF_COT_MAX : -DF_COT_MAX);
      a->tw[3 * nt + (size_t)c] = 0.5 * cot;
      a->tris[3 * nt + (size_t)c] = t[c];
      a->vt_offsets[t[c] + 1]++;
    }
    ++nt;
  }
  a->nt = nt;
  for (size_t i = 0; i < n; ++i) a->vt_offsets[i + 1] += a->vt_offsets[i];
  a->vt = malloc(sizeof(uint32_t) * (nt ? 3 * nt : 1));
  uint32_t *fill = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!a->vt || !fill) {
    free(fill);
    return oom(a, "the vertex triangles");
  }
  memcpy(fill, a->vt_offsets, sizeof(uint32_t) * n);
  for (size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) a->vt[fill[a->tris[3 * t + (size_t)c]]++] = (uint32_t)t;
  free(fill);
  a->data = (df_arap_data){n,         nt,     a->rest,      a->ring_offsets, a->ring_cols,
                           a->ring_w, a->tris, a->tw, a->vt_offsets, a->vt, a->opt.energy == DF_ARAP_SPOKES_AND_RIMS};
  a->weight_sum = df_ref_arap_weight_sum(&a->data);
  return DF_OK;
}

static df_status cl_err(df_arap *a, cl_int rc, const char *what) {
  return df_cl_fail(a->ctx, rc, "arap", what);
}

static void to_float4(const double *src, float *dst, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) dst[4 * i + (size_t)c] = (float)src[3 * i + (size_t)c];
    dst[4 * i + 3] = 0.0f;
  }
}

/* src as float4 pairs, hi = (float)x and lo = (float)(x - hi): the local
 * kernels' energy takes differences of hi + lo (arap.cl, cur_diff). */
static void to_float4_split(const double *src, float *hi, float *lo, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      const double x = src[3 * i + (size_t)c];
      hi[4 * i + (size_t)c] = (float)x;
      lo[4 * i + (size_t)c] = (float)(x - (double)(float)x);
    }
    hi[4 * i + 3] = lo[4 * i + 3] = 0.0f;
  }
}

/* CPU devices: the local step's SVD in float8 lanes, 8 vertices per
 * work-item (PoCL does not vectorise float4 code across work-items);
 * others: a vertex per work-item. DF_ARAP_KERNEL=lanes|vertex overrides
 * (the tests run both). */
static int use_lanes(df_context *ctx) { return df_use_cpu_kernel(ctx, DF_SHAPE_ARAP, "vertex"); }

static df_status upload_static(df_arap *a) {
  dfcl_runtime *rt = a->ctx->cl;
  const size_t n = a->n, nnz = a->ring_offsets[n];
  cl_int rc = CL_SUCCESS;
  const cl_mem_flags ro = CL_MEM_READ_ONLY, rw = CL_MEM_READ_WRITE;
  a->staging = calloc(12 * (n ? n : 1), sizeof(float));
  a->ev = calloc(n ? n : 1, sizeof(float));
  float *w = malloc(sizeof(float) * (nnz ? nnz : 1));
  uint32_t *t4 = calloc(4 * (a->nt ? a->nt : 1), sizeof(uint32_t));
  float *tw4 = calloc(4 * (a->nt ? a->nt : 1), sizeof(float));
  if (!a->staging || !a->ev || !w || !t4 || !tw4) {
    free(w), free(t4), free(tw4);
    return oom(a, "device staging");
  }
  for (size_t k = 0; k < nnz; ++k) w[k] = (float)a->ring_w[k];
  for (size_t t = 0; t < a->nt; ++t)
    for (int c = 0; c < 3; ++c) t4[4 * t + (size_t)c] = a->tris[3 * t + (size_t)c], tw4[4 * t + (size_t)c] = (float)a->tw[3 * t + (size_t)c];
  to_float4(a->rest, a->staging, n);
  a->c_rest = dfcl_buffer(rt, ro, 16 * n, a->staging, &rc);
  a->c_cur = dfcl_buffer(rt, rw, 16 * n, a->staging, &rc);
  a->c_ring_off = dfcl_buffer(rt, ro, 4 * (n + 1), a->ring_offsets, &rc);
  a->c_ring_cols = dfcl_buffer(rt, ro, 4 * nnz, a->ring_cols, &rc);
  a->c_ring_w = dfcl_buffer(rt, ro, 4 * nnz, w, &rc);
  a->c_vt_off = dfcl_buffer(rt, ro, 4 * (n + 1), a->vt_offsets, &rc);
  a->c_vt = dfcl_buffer(rt, ro, 4 * 3 * a->nt, a->vt, &rc);
  a->c_tris = dfcl_buffer(rt, ro, 16 * a->nt, t4, &rc);
  a->c_tw = dfcl_buffer(rt, ro, 16 * a->nt, tw4, &rc);
  memset(a->staging, 0, sizeof(float) * 12 * n);
  a->c_R = dfcl_buffer(rt, rw, 48 * n, a->staging, &rc);
  a->c_b = dfcl_buffer(rt, rw, 16 * n, a->staging, &rc);
  a->c_lo = dfcl_buffer(rt, rw, 16 * n, a->staging, &rc);
  a->c_E = dfcl_buffer(rt, rw, 4 * n, a->staging, &rc);
  free(w), free(t4), free(tw4);
  if (rc != CL_SUCCESS) return cl_err(a, rc, "clCreateBuffer");
  char err[DF_CL_ERR_CAPACITY];
  const char *names[] = {"lanes.clh", "rotation.clh", "arap.cl"};
  const int rims = a->data.rims;
  a->lanes = use_lanes(a->ctx);
  const char *kernels[] = {rims ? (a->lanes ? "arap_local_rims8" : "arap_local_rims")
                                : (a->lanes ? "arap_local_spokes8" : "arap_local_spokes"),
                           rims ? "arap_rhs_rims" : "arap_rhs_spokes"};
  cl_kernel *slots[] = {&a->k_local, &a->k_rhs};
  rc = dfcl_kernels(rt, names, 3, "-cl-std=CL1.2", kernels, 2, slots, err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(a->ctx, rc, "arap", err);
  /* arguments: n, then the buffers in the kernels' order (arap.cl) */
  cl_mem *tri[] = {&a->c_vt_off, &a->c_vt, &a->c_tris, &a->c_tw}, *ring[] = {&a->c_ring_off, &a->c_ring_cols, &a->c_ring_w};
  cl_mem *local[10], *rhs[14];
  int nl = 0, nr = 1; /* rhs: 0 nfree and 1 free_list, set with the handles */
  for (int q = 0; q < (rims ? 4 : 3); ++q) local[nl++] = rims ? tri[q] : ring[q];
  local[nl++] = &a->c_rest, local[nl++] = &a->c_cur, local[nl++] = &a->c_R;
  local[nl++] = &a->c_lo, local[nl++] = &a->c_E;
  for (int q = 0; rims && q < 4; ++q) rhs[nr++] = tri[q];
  for (int q = 0; q < 3; ++q) rhs[nr++] = ring[q];
  a->fixed_arg = (cl_uint)nr + 1;
  rhs[nr++] = &a->c_fixed; /* set with the handles */
  rhs[nr++] = &a->c_rest, rhs[nr++] = &a->c_cur, rhs[nr++] = &a->c_R, rhs[nr++] = &a->c_b;
  dfcl_set_arg(a->k_local, 0, DFCL_UINT(n), &rc);
  for (int q = 0; q < nl; ++q) dfcl_set_arg(a->k_local, (unsigned)q + 1, DFCL_MEM(*local[q]), &rc);
  for (int q = 1; q < nr; ++q)
    if (rhs[q] != &a->c_fixed) dfcl_set_arg(a->k_rhs, (unsigned)q + 1, DFCL_MEM(*rhs[q]), &rc);
  if (rc != CL_SUCCESS) return cl_err(a, rc, "clSetKernelArg");
  return DF_OK;
}

void df_arap_destroy(df_arap *a) {
  if (!a) return;
  cl_mem *bufs[] = {&a->c_rest, &a->c_cur, &a->c_ring_off, &a->c_ring_cols, &a->c_ring_w, &a->c_fixed, &a->c_free,
                    &a->c_R,    &a->c_b,   &a->c_vt_off,   &a->c_vt,        &a->c_tris,   &a->c_tw,
                    &a->c_lo,   &a->c_E};
  for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; ++i) dfcl_mem_release(bufs[i]);
  dfcl_kernel_release(&a->k_local);
  dfcl_kernel_release(&a->k_rhs);
  df_spmat_destroy(a->sp);
  df_csr_free(&a->L);
  df_csr_free(&a->Lff);
  free(a->rest), free(a->ring_offsets), free(a->ring_cols), free(a->ring_w), free(a->tris), free(a->tw);
  free(a->vt_offsets), free(a->vt), free(a->component);
  df_constraints_free(&a->con);
  free(a->x), free(a->R), free(a->b), free(a->bf), free(a->xf), free(a->energies), free(a->energy_sums);
  free(a->staging), free(a->ev);
  free(a);
}

/* ---------------------------------------------------------- handles */

df_status df_arap_set_handles(df_arap *a, const uint32_t *handles, size_t count) {
  if (!a) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = a->ctx;
  df_constraints con;
  df_status st = df_constraints_build(ctx, "df_arap", &a->L, a->component, handles, count, &con);
  if (st) return st;
  /* the reduced system L_ff over the free vertices */
  df_csr ff;
  if ((st = df_csr_restrict(ctx, &a->L, con.free_list, con.nfree, con.free_of, con.nfree, &ff))) {
    df_constraints_free(&con);
    return st;
  }
  df_spmat *sp = NULL;
  cl_mem cfixed = NULL, cfree = NULL;
  double *bf = malloc(sizeof(double) * 3 * (con.nfree ? con.nfree : 1));
  double *xf = malloc(sizeof(double) * 3 * (con.nfree ? con.nfree : 1));
  if (!bf || !xf) {
    st = oom(a, "the reduced system");
    goto fail;
  }
  if (ctx->backend == DF_BACKEND_OPENCL) {
    if ((st = df_spmat_create(ctx, &ff, 0, &sp))) goto fail;
    cl_int rc = CL_SUCCESS;
    cfixed = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, a->n, con.fixed, &rc);
    cfree = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(uint32_t) * con.nfree, con.free_list, &rc);
    dfcl_set_arg(a->k_rhs, 0, DFCL_UINT(con.nfree), &rc);
    dfcl_set_arg(a->k_rhs, 1, DFCL_MEM(cfree), &rc);
    dfcl_set_arg(a->k_rhs, a->fixed_arg, DFCL_MEM(cfixed), &rc);
    if (rc != CL_SUCCESS) {
      st = cl_err(a, rc, "uploading the handle set");
      goto fail;
    }
  }
  /* commit */
  df_constraints_free(&a->con);
  df_csr_free(&a->Lff);
  df_spmat_destroy(a->sp);
  dfcl_mem_release(&a->c_fixed);
  dfcl_mem_release(&a->c_free);
  free(a->bf), free(a->xf);
  a->con = con, a->Lff = ff, a->sp = sp, a->c_fixed = cfixed, a->c_free = cfree, a->bf = bf, a->xf = xf;
  a->xf_valid = 0;
  a->info.handles = count, a->info.free_vertices = con.nfree, a->info.isolated_vertices = con.isolated;
  for (size_t i = 0; i < a->n; ++i) /* isolated vertices stay at rest */
    if (con.fixed[i] == 2) memcpy(a->x + 3 * i, a->rest + 3 * i, sizeof(double) * 3);
  return DF_OK;
fail:
  free(bf), free(xf);
  df_spmat_destroy(sp);
  dfcl_mem_release(&cfixed);
  dfcl_mem_release(&cfree);
  df_csr_free(&ff);
  df_constraints_free(&con);
  return st;
}

static df_status create(df_context *ctx, const df_mesh *m, const uint32_t *handles, size_t count,
                        const df_arap_options *options, df_arap **out);

df_status df_arap_create(df_context *ctx, const df_arap_desc *desc, df_arap **out) {
  if (!desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: desc is NULL");
  return create(ctx, desc->mesh, desc->handles, desc->handle_count, &desc->options, out);
}

static df_status create(df_context *ctx, const df_mesh *m, const uint32_t *handles, size_t count,
                        const df_arap_options *options, df_arap **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: out is NULL");
  *out = NULL;
  if (!ctx) return df_fail(NULL, DF_ERR_INVALID_ARGUMENT, "df_arap_create: ctx is NULL");
  df_status st = df_check_mesh(ctx, "df_arap_create", m, 1, 1);
  if (st) return st;
  df_arap_options opt = options ? *options : (df_arap_options){0};
  if (opt.energy != DF_ARAP_SPOKES && opt.energy != DF_ARAP_SPOKES_AND_RIMS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: options.energy: unknown value %d", (int)opt.energy);
  if (opt.iterations < 0 || opt.max_iterations < 0 || opt.cg_max_iterations < 0 || !(opt.energy_tolerance >= 0) ||
      !(opt.cg_tolerance >= 0))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: negative or NaN option");
  if (opt.energy_tolerance == 0) opt.energy_tolerance = DF_ARAP_DEFAULT_ENERGY_TOLERANCE;
  if (opt.max_iterations == 0) opt.max_iterations = DF_ARAP_DEFAULT_MAX_ITERATIONS;
  if (opt.cg_tolerance == 0) opt.cg_tolerance = DF_ARAP_DEFAULT_CG_TOLERANCE;
  if (!(opt.cg_reduction >= 0) || opt.cg_reduction >= 1)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: cg_reduction %g is not in [0, 1)", opt.cg_reduction);
  if (opt.cg_reduction == 0) opt.cg_reduction = DF_ARAP_DEFAULT_CG_REDUCTION;
  if ((unsigned)opt.preconditioner > DF_PRECONDITIONER_JACOBI)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_create: unknown preconditioner %d", (int)opt.preconditioner);
  if (opt.cg_max_iterations == 0) opt.cg_max_iterations = DF_ARAP_DEFAULT_CG_MAX_ITERATIONS;
  df_arap *a = calloc(1, sizeof *a);
  if (!a) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_arap_create: out of memory");
  a->ctx = ctx, a->opt = opt, a->n = m->vertex_count;
  const size_t n = a->n;
  a->rest = malloc(sizeof(double) * 3 * (n ? n : 1));
  a->x = malloc(sizeof(double) * 3 * (n ? n : 1));
  a->R = malloc(sizeof(double) * 9 * (n ? n : 1));
  a->b = malloc(sizeof(double) * 3 * (n ? n : 1));
  a->energy_sums = malloc(sizeof(double) * (df_block_count(n) + 1));
  if (!a->rest || !a->x || !a->R || !a->b || !a->energy_sums) {
    st = oom(a, "the vertices");
    goto fail;
  }
  for (size_t i = 0; i < 3 * n; ++i) a->rest[i] = a->x[i] = m->positions[i];
  df_laplacian_stats ls;
  if ((st = df_laplacian(ctx, m, DF_LAPLACIAN_COTAN, &a->L, &ls))) goto fail;
  a->info.clamped_cotangents = ls.clamped_cotangents;
  a->info.degenerate_triangles = ls.degenerate_triangles;
  a->info.vertex_count = n;
  if ((st = build_tables(a, m)) || (st = df_components(ctx, &a->L, &a->component))) goto fail;
  if (ctx->backend == DF_BACKEND_OPENCL && (st = upload_static(a))) goto fail;
  if ((st = df_arap_set_handles(a, handles, count))) goto fail;
  *out = a;
  return DF_OK;
fail:
  df_arap_destroy(a);
  return st;
}

df_status df_arap_get_info(const df_arap *a, df_arap_info *info) {
  if (!a || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = a->info;
  return DF_OK;
}

df_status df_arap_reset(df_arap *a) {
  if (!a) return DF_ERR_INVALID_ARGUMENT;
  memcpy(a->x, a->rest, sizeof(double) * 3 * a->n);
  a->xf_valid = 0;
  return DF_OK;
}

/* ------------------------------------------------------------ solve */

/* Host work of an outer iteration in blocks of vertices over the host
 * threads (host/parallel.c): the rotations from the device's float4 rows
 * into doubles, and the energy, its blocks added in order (the same bits
 * for any thread count). */
typedef struct host_job {
  df_arap *a;
  double *sums; /* the energy of each block */
} host_job;

static void rotations_block(void *arg, size_t block) {
  df_arap *a = ((host_job *)arg)->a;
  for (size_t i = block * DF_HOST_BLOCK, e = df_block_end(block, a->n); i < e; ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a->R[9 * i + 3 * (size_t)r + (size_t)c] = a->staging[12 * i + 4 * (size_t)r + (size_t)c];
}

static void energy_block(void *arg, size_t block) {
  host_job *j = arg;
  const size_t i0 = block * DF_HOST_BLOCK, i1 = df_block_end(block, j->a->n);
  if (j->a->ctx->backend != DF_BACKEND_OPENCL) {
    j->sums[block] = df_ref_arap_energy_range(&j->a->data, j->a->x, j->a->R, i0, i1);
    return;
  }
  double e = 0; /* the local kernel's per-vertex energies */
  for (size_t i = i0; i < i1; ++i) e += j->a->ev[i];
  j->sums[block] = e;
}

static double energy(df_arap *a) {
  const size_t blocks = df_block_count(a->n);
  host_job j = {a, a->energy_sums};
  df_parallel_blocks(blocks, energy_block, &j);
  double e = 0;
  for (size_t k = 0; k < blocks; ++k) e += j.sums[k];
  return e;
}

/* Local step: into a->R on the reference; on OpenCL R stays on the device
 * and the kernel's per-vertex energies come back into a->ev instead. */
/* The right-hand side kernel: the free rows of b as float4s into staging
 * (one work-item even with no free row: the kernel guards). */
static cl_int rhs_kernel(df_arap *a) {
  dfcl_runtime *rt = a->ctx->cl;
  const size_t nf = a->con.nfree;
  cl_int rc = dfcl_poison(rt, a->c_b, 16 * a->n);
  dfcl_launch(rt, a->k_rhs, nf ? nf : 1, 0, NULL, &rc);
  dfcl_read(rt, a->c_b, 1, 0, 16 * nf, a->staging, &rc);
  return rc;
}

static df_status local_step(df_arap *a, double *ms) {
  double t0 = df_now_ms();
  if (a->ctx->backend != DF_BACKEND_OPENCL) {
    df_ref_arap_local(&a->data, a->x, a->R);
  } else {
    dfcl_runtime *rt = a->ctx->cl;
    const size_t n = a->n;
    to_float4_split(a->x, a->staging, a->staging + 4 * n, n);
    cl_int rc = CL_SUCCESS;
    dfcl_write(rt, a->c_cur, 0, 0, 16 * n, a->staging, &rc);
    dfcl_write(rt, a->c_lo, 0, 0, 16 * n, a->staging + 4 * n, &rc);
    if (rc == CL_SUCCESS) rc = dfcl_poison(rt, a->c_R, 48 * n);
    if (rc == CL_SUCCESS) rc = dfcl_poison(rt, a->c_E, 4 * n);
    dfcl_launch(rt, a->k_local, a->lanes ? (n + 7) / 8 : n, 0, NULL, &rc);
    dfcl_read(rt, a->c_E, 1, 0, 4 * n, a->ev, &rc);
    if (rc != CL_SUCCESS) return cl_err(a, rc, "local step");
  }
  *ms += df_now_ms() - t0;
  return DF_OK;
}

/* Global step: b from R, then L_ff x_f = b_f by warm-started CG. A CG that
 * stops at its iteration cap is an inexact step, not a failure: started
 * from the previous positions, every CG iterate lowers the step's
 * quadratic energy, so ARAP's energy still does not increase (*inexact
 * counts such steps). Non-finite results and device errors fail. */
static df_status global_step(df_arap *a, double *ms, int *cg_iterations, int *inexact) {
  double t0 = df_now_ms();
  const size_t nf = a->con.nfree;
  const int ocl = a->ctx->backend == DF_BACKEND_OPENCL;
  if (!ocl) { /* b for every vertex, then its free rows */
    df_ref_arap_rhs(&a->data, a->con.fixed, a->x, a->R, a->b);
    for (size_t r = 0; r < nf; ++r) memcpy(a->bf + 3 * r, a->b + 3 * (size_t)a->con.free_list[r], sizeof(double) * 3);
  } else { /* the free rows of b as float4s, in the reduced system's order: the solve takes them as they are */
    cl_int rc = rhs_kernel(a);
    if (rc != CL_SUCCESS) return cl_err(a, rc, "right-hand side");
  }
  /* the free rows of x: xf already, unless a reset or a handle change came
     in between; then xf is also the last solve's answer, whose A x the
     solve reuses */
  const int x_from_last = a->xf_valid;
  if (!a->xf_valid)
    for (size_t r = 0; r < nf; ++r) memcpy(a->xf + 3 * r, a->x + 3 * (size_t)a->con.free_list[r], sizeof(double) * 3);
  a->xf_valid = 0; /* the solve changes xf */
  const df_solve_method method = a->opt.preconditioner == DF_PRECONDITIONER_NONE     ? DF_SOLVE_CG
                                 : a->opt.preconditioner == DF_PRECONDITIONER_JACOBI ? DF_SOLVE_PCG_JACOBI
                                                                                     : DF_SOLVE_PCG_AMG;
  /* the residual is checked after every iteration: a multigrid step meets
     the reduction rule in 1-2 iterations, so sparser checks only add
     iterations (measured in docs/perf.md, "Residual checks") */
  df_solve_options so = {method, a->opt.cg_max_iterations, a->opt.cg_tolerance, 1, a->opt.cg_reduction, x_from_last};
  df_solve_report rep;
  df_status st = ocl ? df_spmat_solve_b4(a->sp, &a->Lff, a->staging, a->xf, &so, &rep)
                      : df_solve_reference(a->ctx, &a->Lff, a->bf, a->xf, &so, &rep);
  *cg_iterations += rep.iterations;
  if (st == DF_ERR_NOT_CONVERGED) {
    for (size_t i = 0; i < 3 * a->con.nfree; ++i)
      if (!isfinite(a->xf[i])) return df_fail(a->ctx, DF_ERR_NON_FINITE, "arap: the global step diverged (non-finite positions)");
    ++*inexact;
    st = DF_OK;
  }
  if (st) return st;
  for (size_t r = 0; r < nf; ++r) memcpy(a->x + 3 * (size_t)a->con.free_list[r], a->xf + 3 * r, sizeof(double) * 3);
  a->xf_valid = 1;
  *ms += df_now_ms() - t0;
  return DF_OK;
}

static df_status run_packed(df_arap *a, const float *targets, float *positions, df_arap_report *report) {
  if (!a) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = a->ctx;
  if (!targets || !positions)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_run: %s is NULL", targets ? "positions" : "targets");
  for (size_t k = 0; k < 3 * a->con.handle_count; ++k)
    if (!isfinite(targets[k]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_arap_run: targets[handle %zu][%zu] is not finite", k / 3, k % 3);
  for (size_t k = 0; k < a->con.handle_count; ++k)
    for (int c = 0; c < 3; ++c) a->x[3 * (size_t)a->con.handles[k] + (size_t)c] = targets[3 * k + (size_t)c];
  const df_arap_options *o = &a->opt;
  const int fixed_count = o->iterations > 0;
  const int cap = fixed_count ? o->iterations : o->max_iterations;
  /* The energy that rounding the positions alone gives: each term
     w |(x_i - x_j) - R e|^2 off by an ulp of the largest coordinate P, in
     the precision the local step sees (float on OpenCL, double on the
     reference). At and below it the energy's relative change is noise. */
  double pmax = 0;
  for (size_t i = 0; i < 3 * a->n; ++i) pmax = fmax(pmax, fabs(a->x[i])), pmax = fmax(pmax, fabs(a->rest[i]));
  const double ulp = ctx->backend == DF_BACKEND_OPENCL ? 0x1p-24 : 0x1p-53;
  const double energy_floor = DF_ARAP_ENERGY_FLOOR_ULPS * ulp * ulp * pmax * pmax * a->weight_sum;
  free(a->energies);
  a->energies = malloc(sizeof(double) * (size_t)(cap + 1));
  if (!a->energies) return oom(a, "the energies");
  df_arap_report rep = {0};
  df_status st = DF_OK;
  int it = 0;
  for (;;) {
    if ((st = local_step(a, &rep.local_ms))) break;
    double e = energy(a);
    a->energies[it] = e;
    if (o->progress) o->progress(o->user, it, e);
    if (it > 0 && !fixed_count) {
      double prev = a->energies[it - 1];
      /* the relative change, or an energy at the rounding floor, where the
         relative change is noise and would never settle */
      if (fabs(prev - e) <= o->energy_tolerance * fabs(prev) || e <= energy_floor) {
        rep.converged = 1;
        break;
      }
    }
    if (fixed_count && e <= energy_floor) rep.converged = 1;
    if (it == cap) break;
    int cg = 0;
    st = global_step(a, &rep.global_ms, &cg, &rep.inexact_steps);
    rep.cg_iterations += cg;
    ++it;
    if (st) break;
  }
  if (fixed_count) rep.converged = 1; /* the requested count ran */
  rep.iterations = it;
  rep.energy = a->energies[it];
  rep.initial_energy = a->energies[0];
  rep.energies = a->energies;
  a->energy_count = it + 1;
  for (size_t i = 0; i < 3 * a->n; ++i) positions[i] = (float)a->x[i];
  if (report) *report = rep;
  if (st) {
    char msg[DF_ERROR_CAPACITY];
    snprintf(msg, sizeof msg, "%s", df_last_error(ctx));
    return df_fail(ctx, st, "df_arap_run: global step of iteration %d: %s", it, msg);
  }
  if (!fixed_count && !rep.converged)
    return df_fail(ctx, DF_ERR_NOT_CONVERGED,
                   "df_arap_run: energy still changing by more than %g (relative) after %d iterations "
                   "(positions hold the last iterate)",
                   o->energy_tolerance, cap);
  return DF_OK;
}

df_status df_arap_run(df_arap *a, const df_arap_input *in, const df_arap_output *out) {
  if (!a) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(a->ctx, DF_ERR_INVALID_ARGUMENT, "df_arap_run: %s is NULL", in ? "out" : "in");
  const void *t;
  void *tc, *p, *ps = NULL;
  df_status st = df_view_in(a->ctx, "in.targets", &in->targets, a->con.handle_count, 12, &t, &tc);
  if (!st) st = df_view_out(a->ctx, "out.positions", &out->positions, a->n, 12, &p, &ps);
  if (!st) st = run_packed(a, t, p, out->report);
  df_view_out_done(&out->positions, a->n, 12, ps, !st || st == DF_ERR_NOT_CONVERGED);
  free(tc);
  return st;
}

/* ---------------------------------------------------- test hooks */

df_status df_arap_kernel_steps(df_arap *a, const double *x, double *R, double *b) {
  if (!a || !x || !R || !b) return DF_ERR_INVALID_ARGUMENT;
  memcpy(a->x, x, sizeof(double) * 3 * a->n);
  a->xf_valid = 0;
  double ms = 0;
  df_status st = local_step(a, &ms);
  if (st) return st;
  if (a->ctx->backend == DF_BACKEND_OPENCL) { /* the rotations the device kept */
    cl_int rc = CL_SUCCESS;
    dfcl_read(a->ctx->cl, a->c_R, 1, 0, 48 * a->n, a->staging, &rc);
    if (rc != CL_SUCCESS) return cl_err(a, rc, "reading the rotations");
    host_job j = {a, NULL};
    df_parallel_blocks(df_block_count(a->n), rotations_block, &j);
  }
  memcpy(R, a->R, sizeof(double) * 9 * a->n);
  if (a->ctx->backend != DF_BACKEND_OPENCL) {
    df_ref_arap_rhs(&a->data, a->con.fixed, a->x, a->R, b);
    return DF_OK;
  }
  const size_t nf = a->con.nfree;
  cl_int rc = rhs_kernel(a);
  if (rc != CL_SUCCESS) return cl_err(a, rc, "right-hand side");
  memset(b, 0, sizeof(double) * 3 * a->n); /* fixed vertices: 0, as the reference */
  for (size_t r = 0; r < nf; ++r)
    for (int c = 0; c < 3; ++c) b[3 * (size_t)a->con.free_list[r] + (size_t)c] = a->staging[4 * r + (size_t)c];
  return DF_OK;
}

const df_arap_data *df_arap_tables(const df_arap *a, const uint8_t **fixed) {
  if (fixed) *fixed = a->con.fixed;
  return &a->data;
}

df_status df_closest_rotations_cl(df_context *ctx, const float *S, float *R, size_t count) {
  if (!ctx || ctx->backend != DF_BACKEND_OPENCL) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "needs OpenCL");
  char err[DF_CL_ERR_CAPACITY];
  const char *names[] = {"lanes.clh", "rotation.clh", "arap.cl"};
  const int lanes = use_lanes(ctx);
  cl_kernel k = NULL;
  cl_int rc = dfcl_kernel(ctx->cl, names, 3, "-cl-std=CL1.2", lanes ? "closest_rotations8" : "closest_rotations", &k,
                          err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(ctx, rc, "arap", err);
  float *buf = calloc(12 * (count ? count : 1), sizeof(float));
  if (!buf) {
    dfcl_kernel_release(&k);
    return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "out of memory");
  }
  for (size_t i = 0; i < count; ++i)
    for (int r = 0; r < 3; ++r) memcpy(buf + 12 * i + 4 * (size_t)r, S + 9 * i + 3 * (size_t)r, 12);
  dfcl_runtime *rt = ctx->cl;
  cl_mem bs = dfcl_buffer(rt, CL_MEM_READ_ONLY, 48 * count, buf, &rc);
  cl_mem br = dfcl_buffer(rt, CL_MEM_READ_WRITE, 48 * count, NULL, &rc);
  DFCL_ARGS(k, &rc, DFCL_UINT(count), DFCL_MEM(bs), DFCL_MEM(br));
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, br, 48 * count);
  dfcl_launch(rt, k, lanes ? (count + 7) / 8 : count, 0, NULL, &rc);
  dfcl_read(rt, br, 1, 0, 48 * count, buf, &rc);
  for (size_t i = 0; i < count; ++i)
    for (int r = 0; r < 3; ++r) memcpy(R + 9 * i + 3 * (size_t)r, buf + 12 * i + 4 * (size_t)r, 12);
  dfcl_kernel_release(&k);
  dfcl_mem_release(&bs);
  dfcl_mem_release(&br);
  free(buf);
  return rc == CL_SUCCESS ? DF_OK : df_cl_fail(ctx, rc, "closest_rotations", "the kernel");
}
