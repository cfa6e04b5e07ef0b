/* Multi-linear skinning: animation space (Merry, Marais & Gain 2006) and
 * multi-weight enveloping (Wang & Phillips 2002), evaluated as v' = X t by
 * kernels/multilinear.cl or the double reference, and fitted to example
 * poses by regularised least squares per vertex (LAPACK). LBS is the
 * special case p_k = w_k xhat (animation space) or w_k,rc = w_k (MWE). */
#include "core/internal.h"
#include "ref/morph.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct df_mls {
  df_context *ctx;
  df_mls_model model;
  size_t n;
  uint32_t K, J;
  uint16_t *joints;   /* n x K */
  double *t;          /* the model's parameters: n x K x 4 (AS) or n x K x 12 (MWE, row-major 3x4) */
  double *rest;       /* n x 3 (MWE) */
  float *dev_params;  /* n x K x 4 floats (AS) or n x K x 16 (MWE, premultiplied columns) */
  float *table;       /* J x 16 */
  cl_mem c_joints, c_params, c_mats, c_out;
  cl_kernel k;
  double last_kernel_ms;
};

static size_t per_slot(df_mls_model m) { return m == DF_MLS_ANIMATION_SPACE ? 4 : 12; }

void df_mls_destroy(df_mls *m) {
  if (!m) return;
  cl_mem *b[] = {&m->c_joints, &m->c_params, &m->c_mats, &m->c_out};
  for (int i = 0; i < 4; ++i) dfcl_mem_release(b[i]);
  dfcl_kernel_release(&m->k);
  free(m->joints), free(m->t), free(m->rest), free(m->dev_params), free(m->table);
  free(m);
}

df_status df_mls_create(df_context *ctx, const df_mls_desc *d, df_mls **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_create: out is NULL");
  *out = NULL;
  if (!ctx || !d || !d->joints || !d->params || (d->model == DF_MLS_MWE && !d->rest_positions))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_create: NULL argument (MWE needs rest_positions)");
  if (d->model != DF_MLS_ANIMATION_SPACE && d->model != DF_MLS_MWE)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_create: unknown model %d", (int)d->model);
  if (d->vertex_count == 0 || d->vertex_count > UINT32_MAX / 64 || d->influences == 0 || d->influences > 8 ||
      d->joint_count == 0 || d->joint_count > 65536)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_create: vertex_count %zu, influences %u (1..8), joint_count %u",
                   d->vertex_count, d->influences, d->joint_count);
  df_mls *m = calloc(1, sizeof *m);
  if (!m) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_mls_create: out of memory");
  m->ctx = ctx, m->model = d->model, m->n = d->vertex_count, m->K = d->influences, m->J = d->joint_count;
  const size_t n = m->n, K = m->K, P = per_slot(m->model), dp = m->model == DF_MLS_ANIMATION_SPACE ? 4 : 16;
  df_status st = DF_OK;
  m->joints = malloc(sizeof(uint16_t) * n * K);
  m->t = malloc(sizeof(double) * n * K * P);
  m->rest = calloc(3 * n, sizeof(double));
  m->dev_params = calloc(n * K * dp, sizeof(float));
  m->table = malloc(sizeof(float) * 16 * m->J);
  if (!m->joints || !m->t || !m->rest || !m->dev_params || !m->table) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_mls_create: out of memory");
    goto fail;
  }
  for (size_t i = 0; i < n * K; ++i) {
    if (d->joints[i] >= m->J) {
      st = df_fail(ctx, DF_ERR_JOINT_INDEX, "df_mls_create: joints[vertex %zu][influence %zu] = %u is not below %u", i / K,
                   i % K, d->joints[i], m->J);
      goto fail;
    }
    m->joints[i] = d->joints[i];
  }
  for (size_t i = 0; i < n * K * P; ++i) {
    if (!isfinite(d->params[i])) {
      st = df_fail(ctx, DF_ERR_NON_FINITE, "df_mls_create: params[vertex %zu][influence %zu][%zu] is not finite",
                   i / (K * P), i / P % K, i % P);
      goto fail;
    }
    m->t[i] = d->params[i];
  }
  if (m->model == DF_MLS_MWE)
    for (size_t i = 0; i < 3 * n; ++i) {
      if (!isfinite(d->rest_positions[i])) {
        st = df_fail(ctx, DF_ERR_NON_FINITE, "df_mls_create: rest_positions[%zu][%zu] is not finite", i / 3, i % 3);
        goto fail;
      }
      m->rest[i] = d->rest_positions[i];
    }
  /* device layout */
  for (size_t v = 0; v < n; ++v)
    for (size_t s = 0; s < K; ++s) {
      const double *t = m->t + (v * K + s) * P;
      float *o = m->dev_params + (v * K + s) * dp;
      if (m->model == DF_MLS_ANIMATION_SPACE) {
        for (int c = 0; c < 4; ++c) o[c] = (float)t[c];
      } else {
        const double xh[4] = {m->rest[3 * v], m->rest[3 * v + 1], m->rest[3 * v + 2], 1.0};
        for (int c = 0; c < 4; ++c)
          for (int r = 0; r < 3; ++r) o[4 * c + r] = (float)(t[4 * r + c] * xh[c]);
      }
    }
  if (ctx->backend == DF_BACKEND_OPENCL) {
    cl_int rc = CL_SUCCESS;
    m->c_joints = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(uint16_t) * n * K, m->joints, &rc);
    m->c_params = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * n * K * dp, m->dev_params, &rc);
    m->c_mats = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * 16 * m->J, NULL, &rc);
    m->c_out = dfcl_buffer(ctx->cl, CL_MEM_WRITE_ONLY, sizeof(float) * 3 * n, NULL, &rc);
    if (rc != CL_SUCCESS) {
      st = df_cl_fail(ctx, rc, "df_mls_create", "clCreateBuffer");
      goto fail;
    }
    char opts[96], err[DF_CL_ERR_CAPACITY];
    snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DINFLUENCES=%u -DMODEL=%d", m->K, m->model == DF_MLS_MWE);
    const char *names[2] = {"skin_common.clh", "multilinear.cl"};
    rc = dfcl_kernel(ctx->cl, names, 2, opts, "skin_multilinear", &m->k, err, sizeof err);
    if (rc != CL_SUCCESS) {
      st = df_cl_fail_err(ctx, rc, "multilinear", err);
      goto fail;
    }
  }
  *out = m;
  return DF_OK;
fail:
  df_mls_destroy(m);
  return st;
}

/* The reference (ref/morph.h), in double. */
static void run_reference(const df_mls *m, const float *mats, float *out) {
  df_ref_multilinear(m->model == DF_MLS_ANIMATION_SPACE, m->n, m->K, m->joints, m->t, m->rest, mats, out);
}

static df_status run_packed(df_mls *m, const float *mats, float *positions) {
  if (!m) return DF_ERR_INVALID_ARGUMENT;
  if (!mats || !positions) return df_fail(m->ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_run: NULL argument");
  for (size_t i = 0; i < 12 * (size_t)m->J; ++i)
    if (!isfinite(mats[i])) return df_fail(m->ctx, DF_ERR_NON_FINITE, "df_mls_run: joint %zu matrix is not finite", i / 12);
  if (m->ctx->backend != DF_BACKEND_OPENCL) {
    run_reference(m, mats, positions);
    return DF_OK;
  }
  for (uint32_t j = 0; j < m->J; ++j)
    for (int c = 0; c < 4; ++c) {
      const float *M = mats + 12 * (size_t)j;
      float *o = m->table + 16 * (size_t)j + 4 * c;
      o[0] = M[c], o[1] = M[4 + c], o[2] = M[8 + c], o[3] = 0;
    }
  dfcl_runtime *rt = m->ctx->cl;
  cl_int rc = CL_SUCCESS;
  dfcl_write(rt, m->c_mats, 0, 0, sizeof(float) * 16 * m->J, m->table, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, m->c_out, sizeof(float) * 3 * m->n);
  DFCL_ARGS(m->k, &rc, DFCL_UINT(m->n), DFCL_MEM(m->c_joints), DFCL_MEM(m->c_params), DFCL_MEM(m->c_mats),
            DFCL_MEM(m->c_out));
  cl_event ev = NULL;
  dfcl_launch(rt, m->k, m->n, 0, &ev, &rc);
  dfcl_read(rt, m->c_out, 1, 0, sizeof(float) * 3 * m->n, positions, &rc);
  if (rc == CL_SUCCESS && ev) m->last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(m->ctx, rc, "df_mls_run", "the multilinear kernel");
  if (!df_check_mode(m->ctx)) return DF_OK;
  float *ref = malloc(sizeof(float) * 3 * m->n);
  if (!ref) return df_fail(m->ctx, DF_ERR_OUT_OF_MEMORY, "df_mls_run: check mode: out of memory");
  run_reference(m, mats, ref);
  double scale = 1, worst = 0;
  size_t wi = 0;
  for (size_t i = 0; i < 3 * m->n; ++i) {
    scale = fmax(scale, fabs(ref[i]));
    if (!(fabs((double)positions[i] - ref[i]) <= worst)) worst = fabs((double)positions[i] - ref[i]), wi = i / 3;
  }
  free(ref);
  if (!(worst <= 1e-4 * scale))
    return df_fail(m->ctx, DF_ERR_CHECK_MISMATCH, "check: multilinear vertex %zu differs from the reference by %g", wi, worst);
  return DF_OK;
}

df_status df_mls_run(df_mls *m, const df_mls_input *in, const df_mls_output *out) {
  if (!m) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(m->ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_run: %s is NULL", in ? "out" : "in");
  const void *mats;
  void *mc, *p, *ps = NULL;
  df_status st = df_view_in(m->ctx, "in.joint_matrices", &in->joint_matrices, m->J, 48, &mats, &mc);
  if (!st) st = df_view_out(m->ctx, "out.positions", &out->positions, m->n, 12, &p, &ps);
  if (!st) st = run_packed(m, mats, p);
  df_view_out_done(&out->positions, m->n, 12, ps, !st);
  free(mc);
  return st;
}

df_status df_mls_from_lbs(df_mls_model model, size_t vertex_count, uint32_t influences, const float *rest_positions,
                          const float *weights, float *params) {
  if (!rest_positions || !weights || !params || (model != DF_MLS_ANIMATION_SPACE && model != DF_MLS_MWE))
    return DF_ERR_INVALID_ARGUMENT;
  for (size_t v = 0; v < vertex_count; ++v)
    for (uint32_t s = 0; s < influences; ++s) {
      const float w = weights[v * influences + s];
      float *p = params + (v * influences + s) * per_slot(model);
      if (model == DF_MLS_ANIMATION_SPACE) {
        for (int c = 0; c < 3; ++c) p[c] = w * rest_positions[3 * v + (size_t)c];
        p[3] = w;
      } else {
        for (int e = 0; e < 12; ++e) p[e] = w;
      }
    }
  return DF_OK;
}

/* ------------------------------------------------------------------ fit */

df_status df_mls_fit(df_context *ctx, const df_mls_fit_desc *d, float *params, df_mls_fit_report *report) {
  if (!ctx || !d || !params || !d->joints || !d->rest_positions || !d->example_matrices || !d->example_positions)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_fit: NULL argument");
  if (d->model != DF_MLS_ANIMATION_SPACE && d->model != DF_MLS_MWE)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_fit: unknown model %d", (int)d->model);
  const size_t n = d->vertex_count, K = d->influences, E = d->example_count, J = d->joint_count;
  const double lambda = d->regularization;
  if (n == 0 || K == 0 || K > 8 || E == 0 || J == 0 || !(lambda >= 0) || !isfinite(lambda))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_mls_fit: vertex_count %zu, influences %zu (1..8), examples %zu, "
                   "regularization %g (>= 0)", n, K, E, lambda);
  for (size_t i = 0; i < n * K; ++i)
    if (d->joints[i] >= J)
      return df_fail(ctx, DF_ERR_JOINT_INDEX, "df_mls_fit: joints[vertex %zu][influence %zu] = %u is not below %zu", i / K,
                     i % K, d->joints[i], J);
  for (size_t i = 0; i < E * J * 12; ++i)
    if (!isfinite(d->example_matrices[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_mls_fit: example %zu joint %zu matrix is not finite", i / (12 * J), i / 12 % J);
  for (size_t i = 0; i < E * n * 3; ++i)
    if (!isfinite(d->example_positions[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_mls_fit: example %zu vertex %zu is not finite", i / (3 * n), i / 3 % n);
  /* unknowns per solve: AS 4K (+1 multiplier), MWE 4K per row */
  const size_t u = 4 * K, rows = d->model == DF_MLS_ANIMATION_SPACE ? 3 * E : E;
  if (lambda == 0 && rows < u - (d->model == DF_MLS_ANIMATION_SPACE))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_mls_fit: %zu examples give %zu equations for %zu unknowns per %s; add examples or regularization",
                   E, rows, u, d->model == DF_MLS_ANIMATION_SPACE ? "vertex" : "vertex row");
  double t0 = df_now_ms();
  double *A = malloc(sizeof(double) * rows * u), *N = malloc(sizeof(double) * (u + 1) * (u + 1)),
         *b = malloc(sizeof(double) * (u + 1)), *p0 = malloc(sizeof(double) * u);
  lapack_int *ipiv = malloc(sizeof(lapack_int) * (u + 1));
  df_status st = DF_OK;
  if (!A || !N || !b || !p0 || !ipiv) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_mls_fit: out of memory");
    goto done;
  }
  double ss = 0;
  size_t count = 0;
  for (size_t v = 0; v < n && !st; ++v) {
    const double xh[4] = {d->rest_positions[3 * v], d->rest_positions[3 * v + 1], d->rest_positions[3 * v + 2], 1.0};
    for (size_t s = 0; s < K; ++s) { /* the prior: LBS with the given weights, else equal weights */
      double w = d->prior_weights ? d->prior_weights[v * K + s] : 1.0 / (double)K;
      for (int c = 0; c < 4; ++c) p0[4 * s + (size_t)c] = d->model == DF_MLS_ANIMATION_SPACE ? w * xh[c] : w;
    }
    const int nr = d->model == DF_MLS_ANIMATION_SPACE ? 1 : 3; /* independent solves */
    for (int r0 = 0; r0 < nr && !st; ++r0) {
      /* rows of A: AS (e, r): sum_s sum_c M^e_s[r][c] p_sc; MWE row r0, e: sum_s sum_c M^e_s[r0][c] xh_c w_s,r0,c */
      for (size_t e = 0; e < E; ++e)
        for (int r = 0; r < (d->model == DF_MLS_ANIMATION_SPACE ? 3 : 1); ++r) {
          const int rr = d->model == DF_MLS_ANIMATION_SPACE ? r : r0;
          double *row = A + (d->model == DF_MLS_ANIMATION_SPACE ? 3 * e + (size_t)r : e) * u;
          for (size_t s = 0; s < K; ++s) {
            const float *M = d->example_matrices + (e * J + d->joints[v * K + s]) * 12;
            for (int c = 0; c < 4; ++c)
              row[4 * s + (size_t)c] = M[4 * rr + c] * (d->model == DF_MLS_ANIMATION_SPACE ? 1.0 : xh[c]);
          }
        }
      const size_t nu = d->model == DF_MLS_ANIMATION_SPACE ? u + 1 : u; /* + the constraint's multiplier */
      memset(N, 0, sizeof(double) * nu * nu);
      for (size_t i = 0; i < u; ++i) {
        for (size_t j = 0; j < u; ++j) {
          double sum = 0;
          for (size_t q = 0; q < rows; ++q) sum += A[q * u + i] * A[q * u + j];
          N[i * nu + j] = sum;
        }
        N[i * nu + i] += lambda;
        double sum = lambda * p0[i];
        for (size_t q = 0; q < rows; ++q) {
          size_t e = d->model == DF_MLS_ANIMATION_SPACE ? q / 3 : q;
          int r = d->model == DF_MLS_ANIMATION_SPACE ? (int)(q % 3) : r0;
          sum += A[q * u + i] * d->example_positions[(e * n + v) * 3 + (size_t)r];
        }
        b[i] = sum;
      }
      if (d->model == DF_MLS_ANIMATION_SPACE) { /* sum_s p_s,w = 1 */
        for (size_t s = 0; s < K; ++s) N[(4 * s + 3) * nu + u] = N[u * nu + 4 * s + 3] = 1;
        b[u] = 1;
      }
      lapack_int info = LAPACKE_dsysv(LAPACK_ROW_MAJOR, 'U', (lapack_int)nu, 1, N, (lapack_int)nu, ipiv, b, 1);
      if (info != 0) {
        st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                     "df_mls_fit: vertex %zu: the least-squares system is singular (its joints do not move independently "
                     "across the examples); add regularization",
                     v);
        break;
      }
      float *out = params + v * K * per_slot(d->model);
      for (size_t s = 0; s < K; ++s)
        for (int c = 0; c < 4; ++c) {
          if (d->model == DF_MLS_ANIMATION_SPACE) out[4 * s + (size_t)c] = (float)b[4 * s + (size_t)c];
          else out[12 * s + 4 * (size_t)r0 + (size_t)c] = (float)b[4 * s + (size_t)c];
        }
      for (size_t q = 0; q < rows; ++q) {
        size_t e = d->model == DF_MLS_ANIMATION_SPACE ? q / 3 : q;
        int r = d->model == DF_MLS_ANIMATION_SPACE ? (int)(q % 3) : r0;
        double y = 0;
        for (size_t i = 0; i < u; ++i) y += A[q * u + i] * b[i];
        double res = y - d->example_positions[(e * n + v) * 3 + (size_t)r];
        ss += res * res, ++count;
      }
    }
  }
  if (!st && report) {
    report->rms = sqrt(ss / (double)(count / 3 ? count / 3 : 1) );
    report->ms = df_now_ms() - t0;
  }
done:
  free(A), free(N), free(b), free(p0), free(ipiv);
  return st;
}

df_status df_mls_get_info(const df_mls *m, df_mls_info *info) {
  if (!m || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = (df_mls_info){m->model, m->n, m->K, m->J, m->last_kernel_ms};
  return DF_OK;
}
