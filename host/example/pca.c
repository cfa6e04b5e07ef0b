/* PCA shape spaces: from N example shapes in correspondence (each a vector
 * of D = 3 x vertices numbers), the mean and the principal components
 * through the N x N Gram matrix of the centred examples (LAPACK dsyevd),
 * which is cheap when N << D: G = X X^T = V L V^T gives the components
 * u_i = X^T v_i / sqrt(l_i) and variances l_i / (N - 1). Double precision
 * on the host; projection and reconstruction are D x k products. */
#include "core/internal.h"

#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct df_pca {
  df_context *ctx;
  size_t n, d, k;      /* examples, dimension, components kept */
  double *mean;        /* d */
  double *comp;        /* k x d, orthonormal rows */
  double *var;         /* k variances, descending */
  double total;        /* total variance (sum over all directions) */
  float *mean_f, *comp_f;
};

void df_pca_destroy(df_pca *p) {
  if (!p) return;
  free(p->mean), free(p->comp), free(p->var), free(p->mean_f), free(p->comp_f);
  free(p);
}

df_status df_pca_fit(df_context *ctx, const df_pca_desc *desc, df_pca **out) {
  if (!out) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_fit: out is NULL");
  *out = NULL;
  if (!desc) return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_fit: desc is NULL");
  const float *examples = desc->examples;
  const size_t count = desc->count, dim = desc->dim;
  if (!examples || count < 2 || dim < 1)
    return df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_fit: need at least 2 examples of dimension >= 1 (got %zu x %zu)",
                   count, dim);
  if (count > 20000) return df_fail(ctx, DF_ERR_UNSUPPORTED, "df_pca_fit: %zu examples: the Gram matrix is dense (<= 20000)", count);
  size_t nd;
  if (!df_mul_ok(count, dim, &nd)) return df_fail(ctx, DF_ERR_SIZE_OVERFLOW, "df_pca_fit: %zu x %zu overflows", count, dim);
  for (size_t i = 0; i < nd; ++i)
    if (!isfinite(examples[i]))
      return df_fail(ctx, DF_ERR_NON_FINITE, "df_pca_fit: example %zu value %zu is not finite", i / dim, i % dim);
  df_pca *p = calloc(1, sizeof *p);
  double *X = malloc(sizeof(double) * nd), *G = calloc(count * count, sizeof(double)), *l = malloc(sizeof(double) * count);
  df_status st = DF_OK;
  if (!p || !X || !G || !l || !(p->mean = calloc(dim, sizeof(double)))) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_pca_fit: out of memory");
    goto done;
  }
  p->ctx = ctx, p->n = count, p->d = dim;
  for (size_t e = 0; e < count; ++e)
    for (size_t j = 0; j < dim; ++j) p->mean[j] += examples[e * dim + j] / (double)count;
  for (size_t e = 0; e < count; ++e)
    for (size_t j = 0; j < dim; ++j) X[e * dim + j] = examples[e * dim + j] - p->mean[j];
  for (size_t a = 0; a < count; ++a)
    for (size_t b = 0; b <= a; ++b) {
      double s = 0;
      for (size_t j = 0; j < dim; ++j) s += X[a * dim + j] * X[b * dim + j];
      G[a * count + b] = G[b * count + a] = s;
    }
  lapack_int info = LAPACKE_dsyevd(LAPACK_ROW_MAJOR, 'V', 'L', (lapack_int)count, G, (lapack_int)count, l);
  if (info != 0) {
    st = df_fail(ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_fit: LAPACK dsyevd failed (%d)", (int)info);
    goto done;
  }
  /* ascending from LAPACK; keep the non-negligible ones, largest first */
  double lmax = l[count - 1];
  p->total = 0;
  for (size_t i = 0; i < count; ++i) p->total += fmax(l[i], 0.0) / (double)(count - 1);
  size_t k = 0;
  for (size_t i = count; i-- > 0;)
    if (l[i] > 1e-12 * lmax && l[i] > 0) ++k;
  p->k = k;
  p->comp = malloc(sizeof(double) * (k ? k : 1) * dim);
  p->var = malloc(sizeof(double) * (k ? k : 1));
  if (!p->comp || !p->var) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_pca_fit: out of memory");
    goto done;
  }
  for (size_t c = 0; c < k; ++c) {
    size_t i = count - 1 - c; /* column i of V (row-major: G[r * count + i]) */
    double s = 1.0 / sqrt(l[i]);
    for (size_t j = 0; j < dim; ++j) {
      double u = 0;
      for (size_t r = 0; r < count; ++r) u += X[r * dim + j] * G[r * count + i];
      p->comp[c * dim + j] = u * s;
    }
    p->var[c] = l[i] / (double)(count - 1);
  }
  p->mean_f = malloc(sizeof(float) * dim);
  p->comp_f = malloc(sizeof(float) * (k ? k : 1) * dim);
  if (!p->mean_f || !p->comp_f) {
    st = df_fail(ctx, DF_ERR_OUT_OF_MEMORY, "df_pca_fit: out of memory");
    goto done;
  }
  for (size_t j = 0; j < dim; ++j) p->mean_f[j] = (float)p->mean[j];
  for (size_t i = 0; i < k * dim; ++i) p->comp_f[i] = (float)p->comp[i];
done:
  free(X), free(G), free(l);
  if (st) {
    df_pca_destroy(p);
    return st;
  }
  *out = p;
  return DF_OK;
}

df_status df_pca_get_info(const df_pca *p, df_pca_info *info) {
  if (!p || !info) return DF_ERR_INVALID_ARGUMENT;
  info->examples = p->n, info->dim = p->d, info->components = p->k, info->total_variance = p->total;
  info->variances = p->var;
  info->mean = p->mean_f, info->basis = p->comp_f;
  return DF_OK;
}

df_status df_pca_components_for(const df_pca *p, double fraction, size_t *count) {
  if (!p || !count) return DF_ERR_INVALID_ARGUMENT;
  if (!(fraction >= 0 && fraction <= 1))
    return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_components_for: fraction %g is not in [0, 1]", fraction);
  *count = 0;
  if (p->k == 0 || !(p->total > 0)) return DF_OK;
  double acc = 0;
  for (size_t c = 0; c < p->k; ++c) {
    acc += p->var[c];
    if (acc >= fraction * p->total * (1 - 1e-12)) return *count = c + 1, DF_OK;
  }
  *count = p->k;
  return DF_OK;
}

static df_status project_packed(const df_pca *p, const float *x, size_t k, float *coeffs) {
  if (!p || !x || (!coeffs && k)) return DF_ERR_INVALID_ARGUMENT;
  if (k > p->k) return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_project: %zu components asked, %zu exist", k, p->k);
  for (size_t c = 0; c < k; ++c) {
    double s = 0;
    for (size_t j = 0; j < p->d; ++j) s += p->comp[c * p->d + j] * ((double)x[j] - p->mean[j]);
    coeffs[c] = (float)s;
  }
  return DF_OK;
}

df_status df_pca_project(const df_pca *p, const df_view *shape, size_t count, const df_view_mut *coefficients) {
  if (!p || !shape || !coefficients) return DF_ERR_INVALID_ARGUMENT;
  if (count > p->k)
    return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_project: %zu components asked, %zu exist", count, p->k);
  const void *x;
  void *xc, *c, *cs = NULL;
  df_status st = df_view_in(p->ctx, "shape", shape, p->d, 4, &x, &xc);
  if (!st) st = df_view_out(p->ctx, "coefficients", coefficients, count, 4, &c, &cs);
  if (!st) st = project_packed(p, x, count, c);
  df_view_out_done(coefficients, count, 4, cs, !st);
  free(xc);
  return st;
}

static df_status run_packed(const df_pca *p, const float *coeffs, size_t k, float *x) {
  if (!p || !x || (!coeffs && k)) return DF_ERR_INVALID_ARGUMENT;
  if (k > p->k) return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_run: %zu components asked, %zu exist", k, p->k);
  for (size_t j = 0; j < p->d; ++j) {
    double s = p->mean[j];
    for (size_t c = 0; c < k; ++c) s += (double)coeffs[c] * p->comp[c * p->d + j];
    x[j] = (float)s;
  }
  return DF_OK;
}

df_status df_pca_run(const df_pca *p, const df_pca_input *in, const df_pca_output *out) {
  if (!p || !in || !out) return DF_ERR_INVALID_ARGUMENT;
  if (in->count > p->k)
    return df_fail(p->ctx, DF_ERR_INVALID_ARGUMENT, "df_pca_run: %zu components asked, %zu exist", in->count, p->k);
  const void *c;
  void *cc, *x, *xs = NULL;
  df_status st = df_view_in(p->ctx, "in.coefficients", &in->coefficients, in->count, 4, &c, &cc);
  if (!st) st = df_view_out(p->ctx, "out.shape", &out->shape, p->d, 4, &x, &xs);
  if (!st) st = run_packed(p, c, in->count, x);
  df_view_out_done(&out->shape, p->d, 4, xs, !st);
  free(cc);
  return st;
}
