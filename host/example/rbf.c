/* Radial basis function interpolation: fit on the host (LAPACK's symmetric
 * indefinite solver, with the reciprocal condition number reported),
 * evaluation on the device (kernels/rbf.cl) or in double on the reference
 * path. docs/algorithms.md has the equations and the kernel / tail rules. */
#include "core/internal.h"
#include "ref/rbf.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RBF_MAX_DIM 16
#define RBF_MAX_OUTPUTS 32
#define RBF_MAX_CENTERS 8192
#define RBF_TILE 64

struct df_rbf {
  df_context *ctx;
  df_rbf_desc d;        /* pointers not kept */
  double *centers;      /* K x dim */
  double *weights;      /* K x m */
  double *tail;         /* (1 + dim) x m, zeros when unused */
  df_rbf_info info;
  cl_mem c_centers, c_weights, c_tail, c_q, c_out;
  size_t cap_q;
  cl_kernel k;
  int vec8; /* rbf_eval8 (CPU devices) instead of the tiled kernel */
};

void df_rbf_destroy(df_rbf *r) {
  if (!r) return;
  cl_mem *b[] = {&r->c_centers, &r->c_weights, &r->c_tail, &r->c_q, &r->c_out};
  for (size_t i = 0; i < 5; ++i) dfcl_mem_release(b[i]);
  dfcl_kernel_release(&r->k);
  free(r->centers), free(r->weights), free(r->tail);
  free(r);
}

static int tail_terms(const df_rbf *r) {
  return r->d.tail == DF_RBF_TAIL_NONE ? 0 : r->d.tail == DF_RBF_TAIL_CONSTANT ? 1 : 1 + (int)r->d.dim;
}

/* Conditionally positive definite order of the kernel (the tail must hold
 * every polynomial of degree order - 1): 0 for Gaussian / IMQ. */
static int cpd_order(const df_rbf_desc *d) {
  if (d->kernel == DF_RBF_POLYHARMONIC) return (int)(d->power + 1) / 2;
  if (d->kernel == DF_RBF_POLYHARMONIC_LOG) return (int)d->power / 2 + 1;
  return 0;
}

typedef struct keyed {
  const float *p;
  size_t i;
  uint32_t dim;
} keyed;

static int cmp_point(const void *a, const void *b) {
  const keyed *x = a, *y = b;
  for (uint32_t d = 0; d < x->dim; ++d)
    if (x->p[d] != y->p[d]) return x->p[d] < y->p[d] ? -1 : 1;
  return (x->i > y->i) - (x->i < y->i);
}

static df_status check_desc(df_context *ctx, const df_rbf_desc *d) {
  if (d->dim < 1 || d->dim > RBF_MAX_DIM)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: dim = %u (need 1..%d)", d->dim, RBF_MAX_DIM);
  if (d->outputs < 1 || d->outputs > RBF_MAX_OUTPUTS)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: outputs = %u (need 1..%d)", d->outputs, RBF_MAX_OUTPUTS);
  if (d->center_count < 1 || !d->centers || !d->values)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: need at least one center with values");
  if (d->center_count > RBF_MAX_CENTERS)
    return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_rbf_fit: %zu centers: the dense fit is limited to %d", d->center_count,
                   RBF_MAX_CENTERS);
  if (d->kernel < DF_RBF_GAUSSIAN || d->kernel > DF_RBF_POLYHARMONIC_LOG)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: unknown kernel %d", (int)d->kernel);
  if (d->tail < DF_RBF_TAIL_NONE || d->tail > DF_RBF_TAIL_LINEAR)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: unknown tail %d", (int)d->tail);
  if ((d->kernel == DF_RBF_GAUSSIAN || d->kernel == DF_RBF_INVERSE_MULTIQUADRIC) && !(d->shape > 0 && isfinite(d->shape)))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: shape = %g (need > 0)", d->shape);
  if (d->kernel == DF_RBF_POLYHARMONIC && (d->power % 2 == 0 || d->power == 0))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: polyharmonic r^k needs an odd k (got %u; even k use r^k log r)",
                   d->power);
  if (d->kernel == DF_RBF_POLYHARMONIC_LOG && (d->power % 2 || d->power == 0))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: r^k log r needs an even k >= 2 (got %u)", d->power);
  if (!(d->smoothing >= 0) || !isfinite(d->smoothing))
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: smoothing = %g (need >= 0)", d->smoothing);
  int order = cpd_order(d), degree = (int)d->tail - 1; /* tail degree: -1 none, 0, 1 */
  if (order - 1 > 1)
    return df_fail(ctx, DF_ERR_UNSUPPORTED,
                   "df_rbf_fit: %s with k = %u is conditionally positive definite of order %d and needs a polynomial "
                   "tail of degree %d; tails up to degree 1 are supported (use k <= %d)",
                   d->kernel == DF_RBF_POLYHARMONIC ? "r^k" : "r^k log r", d->power, order, order - 1,
                   d->kernel == DF_RBF_POLYHARMONIC ? 3 : 2);
  if (degree < order - 1)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                   "df_rbf_fit: %s with k = %u is conditionally positive definite of order %d: it needs a polynomial "
                   "tail of degree >= %d (tail %s given), or the system may be singular",
                   d->kernel == DF_RBF_POLYHARMONIC ? "r^k" : "r^k log r", d->power, order, order - 1,
                   d->tail == DF_RBF_TAIL_NONE ? "none" : "constant");
  const size_t K = d->center_count;
  for (size_t i = 0; i < K * d->dim; ++i)
    if (!isfinite(d->centers[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_rbf_fit: centers[%zu][%zu] is not finite", i / d->dim, i % d->dim);
  for (size_t i = 0; i < K * d->outputs; ++i)
    if (!isfinite(d->values[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_rbf_fit: values[%zu][%zu] is not finite", i / d->outputs, i % d->outputs);
  if (d->smoothing == 0) { /* repeated centers make the interpolation system singular */
    keyed *k = malloc(sizeof *k * K);
    if (!k) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rbf_fit: out of memory");
    for (size_t i = 0; i < K; ++i) k[i] = (keyed){d->centers + (size_t)d->dim * i, i, d->dim};
    qsort(k, K, sizeof *k, cmp_point);
    for (size_t i = 1; i < K; ++i)
      if (!memcmp(k[i].p, k[i - 1].p, sizeof(float) * d->dim)) {
        size_t a = k[i - 1].i, b = k[i].i;
        free(k);
        return df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                       "df_rbf_fit: centers %zu and %zu coincide: the interpolation system is singular (merge them, "
                       "or set smoothing > 0 to fit in the least-squares sense)",
                       a, b);
      }
    free(k);
  }
  return DF_OK;
}

static df_status upload(df_rbf *r) {
  dfcl_runtime *rt = r->ctx->cl;
  const size_t K = r->d.center_count, dim = r->d.dim, m = r->d.outputs;
  float *c = malloc(sizeof(float) * K * dim), *w = malloc(sizeof(float) * K * m), *t = malloc(sizeof(float) * (1 + dim) * m);
  if (!c || !w || !t) {
    free(c), free(w), free(t);
    return df_fail(r->ctx, DF_ERR_OUT_OF_MEMORY, "df_rbf_fit: out of memory");
  }
  for (size_t i = 0; i < K * dim; ++i) c[i] = (float)r->centers[i];
  for (size_t i = 0; i < K * m; ++i) w[i] = (float)r->weights[i];
  for (size_t i = 0; i < (1 + dim) * m; ++i) t[i] = (float)r->tail[i];
  cl_int rc = CL_SUCCESS;
  r->c_centers = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * K * dim, c, &rc);
  r->c_weights = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * K * m, w, &rc);
  r->c_tail = dfcl_buffer(rt, CL_MEM_READ_ONLY, sizeof(float) * (1 + dim) * m, t, &rc);
  free(c), free(w), free(t);
  if (rc != CL_SUCCESS)
    return df_cl_fail(r->ctx, rc, "df_rbf_fit", "clCreateBuffer");
  char opts[256], err[DF_CL_ERR_CAPACITY];
  snprintf(opts, sizeof opts, "-cl-std=CL1.2 -DDIM=%u -DM=%u -DTILE=%d -DKERNEL=%d -DPOWER=%u -DTAIL=%d", r->d.dim,
           r->d.outputs, RBF_TILE, (int)r->d.kernel, r->d.power, (int)r->d.tail - 1);
  const char *names[] = {"rbf.cl"};
  /* CPU devices: 8 queries per work-item in float8 lanes; others: tiles in
   * local memory. DF_RBF_KERNEL=tiled|vec8 overrides (tests run both). */
  r->vec8 = df_use_cpu_kernel(r->ctx, DF_SHAPE_RBF, "tiled");
  rc = dfcl_kernel(rt, names, 1, opts, r->vec8 ? "rbf_eval8" : "rbf_eval", &r->k, err, sizeof err);
  if (rc != CL_SUCCESS) return df_cl_fail_err(r->ctx, rc, "rbf", err);
  return DF_OK;
}

df_status df_rbf_fit(df_context *ctx, const df_rbf_desc *desc, df_rbf **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: out is NULL");
  *out = NULL;
  if (!ctx || !desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: NULL argument");
  df_status st = check_desc(ctx, desc);
  if (st) return st;
  df_rbf *r = calloc(1, sizeof *r);
  if (!r) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rbf_fit: out of memory");
  r->ctx = ctx, r->d = *desc;
  r->d.centers = r->d.values = NULL;
  double t0 = df_now_ms();
  const size_t K = desc->center_count, dim = desc->dim, m = desc->outputs, p = (size_t)tail_terms(r), N = K + p;
  double *A = calloc(N * N, sizeof(double)), *B = calloc(N * m, sizeof(double));
  lapack_int *ipiv = malloc(sizeof(lapack_int) * N);
  r->centers = malloc(sizeof(double) * K * dim);
  r->weights = malloc(sizeof(double) * K * m);
  r->tail = calloc((1 + dim) * m, sizeof(double));
  if (!A || !B || !ipiv || !r->centers || !r->weights || !r->tail) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rbf_fit: out of memory for a %zu x %zu system", N, N);
    goto done;
  }
  for (size_t i = 0; i < K * dim; ++i) r->centers[i] = desc->centers[i];
  /* [Phi + lambda I, P; P^T, 0] [w; c] = [f; 0] */
  for (size_t i = 0; i < K; ++i) {
    for (size_t j = 0; j <= i; ++j) {
      double r2 = 0;
      for (size_t d = 0; d < dim; ++d) {
        double t = r->centers[dim * i + d] - r->centers[dim * j + d];
        r2 += t * t;
      }
      double v = df_ref_rbf_phi((int)desc->kernel, (int)desc->power, desc->shape, sqrt(r2));
      A[N * i + j] = A[N * j + i] = v;
    }
    A[N * i + i] += desc->smoothing;
    if (p >= 1) A[N * i + K] = A[N * K + i] = 1.0;
    for (size_t d = 0; p > 1 && d < dim; ++d) A[N * i + K + 1 + d] = A[N * (K + 1 + d) + i] = r->centers[dim * i + d];
    for (size_t o = 0; o < m; ++o) B[m * i + o] = desc->values[m * i + o];
  }
  double anorm = LAPACKE_dlansy(LAPACK_ROW_MAJOR, '1', 'L', (lapack_int)N, A, (lapack_int)N);
  lapack_int info = LAPACKE_dsytrf(LAPACK_ROW_MAJOR, 'L', (lapack_int)N, A, (lapack_int)N, ipiv);
  double rcond = 0;
  if (info == 0) info = LAPACKE_dsycon(LAPACK_ROW_MAJOR, 'L', (lapack_int)N, A, (lapack_int)N, ipiv, anorm, &rcond);
  r->info.rcond = info == 0 ? rcond : 0;
  if (info != 0 || !(rcond > 1e-15)) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT,
                 "df_rbf_fit: the %zu x %zu system is singular to working precision (reciprocal condition %.2g): "
                 "centers too close for this shape parameter%s, or fewer well-spread centers than the tail needs "
                 "(%zu terms); smoothing > 0 regularises",
                 N, N, rcond, desc->kernel <= DF_RBF_INVERSE_MULTIQUADRIC ? " (a flat kernel)" : "", p);
    goto done;
  }
  info = LAPACKE_dsytrs(LAPACK_ROW_MAJOR, 'L', (lapack_int)N, (lapack_int)m, A, (lapack_int)N, ipiv, B, (lapack_int)m);
  if (info != 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_fit: LAPACK dsytrs failed (%d)", (int)info);
    goto done;
  }
  for (size_t i = 0; i < K * m; ++i) r->weights[i] = B[i];
  for (size_t i = 0; i < p * m; ++i) r->tail[i] = B[K * m + i];
  /* How much float evaluation can lose: the largest sum |w_k| phi_max
   * (plus the tail's size over the centers' box) relative to the largest
   * |f|. phi_max is 1 for Gaussian / IMQ, diameter^k (log-scaled) else. */
  {
    double lo[RBF_MAX_DIM], hi[RBF_MAX_DIM], diam2 = 0, fmaxv = 1e-300, worst = 0;
    for (size_t dd = 0; dd < dim; ++dd) lo[dd] = INFINITY, hi[dd] = -INFINITY;
    for (size_t i = 0; i < K; ++i)
      for (size_t dd = 0; dd < dim; ++dd)
        lo[dd] = fmin(lo[dd], r->centers[dim * i + dd]), hi[dd] = fmax(hi[dd], r->centers[dim * i + dd]);
    for (size_t dd = 0; dd < dim; ++dd) diam2 += (hi[dd] - lo[dd]) * (hi[dd] - lo[dd]);
    double diam = sqrt(diam2), phimax = desc->kernel <= DF_RBF_INVERSE_MULTIQUADRIC ? 1.0
                                        : fmax(df_ref_rbf_phi((int)desc->kernel, (int)desc->power, 0, diam), 1.0);
    for (size_t i = 0; i < K * m; ++i) fmaxv = fmax(fmaxv, fabs(desc->values[i]));
    for (size_t o = 0; o < m; ++o) {
      double sw = 0, st2 = p ? fabs(r->tail[o]) : 0;
      for (size_t i = 0; i < K; ++i) sw += fabs(r->weights[m * i + o]);
      for (size_t dd = 0; p > 1 && dd < dim; ++dd) st2 += fabs(r->tail[(1 + dd) * m + o]) * fmax(fabs(lo[dd]), fabs(hi[dd]));
      worst = fmax(worst, (sw * phimax + st2) / fmaxv);
    }
    r->info.eval_condition = worst;
  }
  r->info.center_count = K, r->info.dim = desc->dim, r->info.outputs = desc->outputs;
  r->info.fit_ms = df_now_ms() - t0;
  if (ctx->backend == DF_BACKEND_OPENCL) st = upload(r);
done:
  free(A), free(B), free(ipiv);
  if (st) {
    df_rbf_destroy(r);
    return st;
  }
  *out = r;
  return DF_OK;
}

df_status df_rbf_get_info(const df_rbf *r, df_rbf_info *info) {
  if (!r || !info) return DF_ERR_INVALID_ARGUMENT;
  *info = r->info;
  return DF_OK;
}

df_status df_rbf_get_weights(const df_rbf *r, double *weights, double *tail) {
  if (!r || !weights) return DF_ERR_INVALID_ARGUMENT;
  const size_t K = r->d.center_count, m = r->d.outputs;
  memcpy(weights, r->weights, sizeof(double) * K * m);
  if (tail) memcpy(tail, r->tail, sizeof(double) * (1 + r->d.dim) * m);
  return DF_OK;
}

static void ref_eval(const df_rbf *r, const float *q, size_t n, float *out) {
  df_ref_rbf_eval((int)r->d.kernel, (int)r->d.power, r->d.shape, (int)r->d.tail - 1, r->d.dim, r->d.outputs,
                  r->d.center_count, r->centers, r->weights, r->tail, n, q, out);
}

static df_status run_packed(df_rbf *r, const float *queries, size_t count, float *out) {
  if (!r) return DF_ERR_INVALID_ARGUMENT;
  df_context *ctx = r->ctx;
  if ((!queries || !out) && count)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_run: %s is NULL", queries ? "out" : "queries");
  if (count > UINT32_MAX) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "df_rbf_run: %zu queries (at most 2^32 - 1)", count);
  const size_t dim = r->d.dim, m = r->d.outputs;
  for (size_t i = 0; i < count * dim; ++i)
    if (!isfinite(queries[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_rbf_run: queries[%zu][%zu] is not finite", i / dim, i % dim);
  double t0 = df_now_ms();
  if (count == 0) return DF_OK;
  if (ctx->backend != DF_BACKEND_OPENCL) {
    ref_eval(r, queries, count, out);
    r->info.last_run_ms = df_now_ms() - t0;
    return DF_OK;
  }
  cl_int rc = CL_SUCCESS;
  if (count > r->cap_q) {
    dfcl_mem_release(&r->c_q);
    dfcl_mem_release(&r->c_out);
    r->c_q = dfcl_buffer(ctx->cl, CL_MEM_READ_ONLY, sizeof(float) * count * dim, NULL, &rc);
    r->c_out = dfcl_buffer(ctx->cl, CL_MEM_WRITE_ONLY, sizeof(float) * count * m, NULL, &rc);
    if (rc != CL_SUCCESS) {
      r->cap_q = 0;
      return df_cl_fail(ctx, rc, "df_rbf_run", "clCreateBuffer");
    }
    r->cap_q = count;
  }
  dfcl_runtime *rt = ctx->cl;
  dfcl_write(rt, r->c_q, 0, 0, sizeof(float) * count * dim, queries, &rc);
  dfcl_out o = {.dev = r->c_out, .dst = out, .elem = sizeof(float) * m, .rows = count, .stride = sizeof(float) * m};
  dfcl_outs_bind(rt, &o, 1, &rc);
  if (rc == CL_SUCCESS) rc = dfcl_poison(rt, o.mem, sizeof(float) * count * m);
  DFCL_ARGS(r->k, &rc, DFCL_UINT(count), DFCL_UINT(r->d.center_count), DFCL_FLOAT(r->d.shape), DFCL_MEM(r->c_centers),
            DFCL_MEM(r->c_weights), DFCL_MEM(r->c_tail), DFCL_MEM(r->c_q), DFCL_MEM(o.mem));
  cl_event ev = NULL;
  /* vec8: 8 queries per work-item, the group the runtime's; tiled: RBF_TILE per group */
  if (r->vec8) dfcl_launch(rt, r->k, (count + 7) / 8, 0, &ev, &rc);
  else dfcl_launch(rt, r->k, count, RBF_TILE, &ev, &rc);
  dfcl_outs_finish(rt, &o, 1, &rc);
  if (ev && rc == CL_SUCCESS) r->info.last_kernel_ms = dfcl_event_ms(ev);
  dfcl_event_release(&ev);
  if (rc != CL_SUCCESS) return df_cl_fail(ctx, rc, "df_rbf_run", "the evaluation");
  r->info.last_run_ms = df_now_ms() - t0;
  if (df_check_mode(ctx)) { /* check mode: the reference on the same queries */
    float *ref = malloc(sizeof(float) * count * m);
    if (!ref) return df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_rbf_run: check mode: out of memory");
    ref_eval(r, queries, count, ref);
    double scale = 1e-30, worst = 0;
    size_t wi = 0;
    for (size_t i = 0; i < count * m; ++i) scale = fmax(scale, fabs(ref[i]));
    for (size_t i = 0; i < count * m; ++i)
      if (!(fabs((double)out[i] - ref[i]) <= worst)) worst = fabs((double)out[i] - ref[i]), wi = i;
    free(ref);
    if (!(worst <= 1e-4 * scale))
      return df_fail(ctx, DF_ERR_CHECK_MISMATCH, "check: RBF query %zu output %zu differs from the reference by %g (tolerance %g)",
                     wi / m, wi % m, worst, 1e-4 * scale);
  }
  return DF_OK;
}

df_status df_rbf_run(df_rbf *r, const df_rbf_input *in, const df_rbf_output *out) {
  if (!r) return DF_ERR_INVALID_ARGUMENT;
  if (!in || !out) return df_fail(r->ctx, DF_ERR_INVALID_ARGUMENT, "df_rbf_run: %s is NULL", in ? "out" : "in");
  const void *q;
  void *qc, *v, *vs = NULL;
  const size_t qe = sizeof(float) * r->d.dim, ve = sizeof(float) * r->d.outputs;
  df_status st = df_view_in(r->ctx, "in.queries", &in->queries, in->count, qe, &q, &qc);
  if (!st) st = df_view_out(r->ctx, "out.values", &out->values, in->count, ve, &v, &vs);
  if (!st) st = run_packed(r, q, in->count, v);
  df_view_out_done(&out->values, in->count, ve, vs, !st);
  free(qc);
  return st;
}
