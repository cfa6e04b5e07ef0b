/* PCA shape spaces: training shapes reconstructed with all components,
 * variances against a direct eigen-decomposition of the covariance
 * (LAPACK on the dim x dim matrix), orthonormal components, the count for
 * a variance target, bad input. */
#include "test_util.h"

#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* N shapes of dim numbers: a mean plus 4 modes of decreasing size plus noise. */
static float *make_examples(size_t n, size_t dim) {
  float *x = malloc(sizeof(float) * n * dim);
  double modes[4][300];
  for (int m = 0; m < 4; ++m)
    for (size_t j = 0; j < dim; ++j) modes[m][j] = sin((m + 1) * 0.05 * (double)j + m);
  for (size_t e = 0; e < n; ++e) {
    double a[4];
    for (int m = 0; m < 4; ++m) a[m] = tu_uniform(-1, 1) * pow(0.4, m);
    for (size_t j = 0; j < dim; ++j) {
      double v = 0.1 * (double)j + tu_uniform(-1e-3, 1e-3);
      for (int m = 0; m < 4; ++m) v += a[m] * modes[m][j];
      x[e * dim + j] = (float)v;
    }
  }
  return x;
}

static void test_reconstruct_and_variance(void **state) {
  (void)state;
  const size_t n = 12, dim = 300;
  float *x = make_examples(n, dim);
  df_pca *p;
  assert_int_equal(df_pca_fit(tu_ref_ctx, &(df_pca_desc){x, n, dim}, &p), DF_OK);
  df_pca_info info;
  assert_int_equal(df_pca_get_info(p, &info), DF_OK);
  assert_int_equal(info.components, n - 1); /* noise makes every direction count */
  /* every training shape from all components */
  float *c = malloc(sizeof(float) * info.components), *y = malloc(sizeof(float) * dim);
  double err = 0, scale = 0;
  for (size_t e = 0; e < n; ++e) {
    assert_int_equal(df_pca_project(p, &DF_VIEW(x + e * dim, dim), info.components, &DF_VIEW_MUT(c, info.components)), DF_OK);
    assert_int_equal(df_pca_run(p, &(df_pca_input){info.components, DF_VIEW(c, info.components)}, &(df_pca_output){DF_VIEW_MUT(y, dim)}), DF_OK);
    for (size_t j = 0; j < dim; ++j) err = fmax(err, fabs(y[j] - x[e * dim + j])), scale = fmax(scale, fabs(x[e * dim + j]));
  }
  printf("PCA: training shapes reconstructed with all %zu components to %.2e (of %.1f)\n", info.components, err, scale);
  assert_true(err < 1e-5 * scale);
  /* orthonormal components */
  for (size_t a = 0; a < info.components; ++a)
    for (size_t b = 0; b <= a; ++b) {
      double d = 0;
      for (size_t j = 0; j < dim; ++j) d += (double)info.basis[a * dim + j] * info.basis[b * dim + j];
      assert_true(fabs(d - (a == b)) < 1e-5);
    }
  /* the variances against LAPACK on the dim x dim covariance */
  double *C = calloc(dim * dim, sizeof(double)), *w = malloc(sizeof(double) * dim);
  for (size_t a = 0; a < dim; ++a)
    for (size_t b = 0; b <= a; ++b) {
      double s = 0;
      for (size_t e = 0; e < n; ++e) s += ((double)x[e * dim + a] - info.mean[a]) * ((double)x[e * dim + b] - info.mean[b]);
      C[a * dim + b] = C[b * dim + a] = s / (double)(n - 1);
    }
  assert_int_equal(LAPACKE_dsyevd(LAPACK_ROW_MAJOR, 'N', 'L', (lapack_int)dim, C, (lapack_int)dim, w), 0);
  double total = 0, vmax = 0;
  for (size_t i = 0; i < dim; ++i) total += w[i];
  for (size_t c2 = 0; c2 < info.components; ++c2) {
    double direct = w[dim - 1 - c2];
    vmax = tu_max(vmax, fabs(info.variances[c2] - direct) / w[dim - 1]);
  }
  printf("PCA: variances vs the direct eigen-decomposition: max difference %.2e (relative to the largest); total %.6g vs %.6g\n",
         vmax, info.total_variance, total);
  assert_true(vmax < 1e-6);
  assert_true(fabs(info.total_variance - total) < 1e-6 * total);
  /* explained-variance targets: 4 modes of ratios 1, .16, .026, .004 dominate */
  size_t k95, k100, k0;
  assert_int_equal(df_pca_components_for(p, 0.95, &k95), DF_OK);
  assert_int_equal(df_pca_components_for(p, 1.0, &k100), DF_OK);
  assert_int_equal(df_pca_components_for(p, 1.5, &k0), DF_ERR_INVALID_ARGUMENT);
  double acc = 0;
  for (size_t i = 0; i < k95; ++i) acc += info.variances[i];
  assert_true(acc >= 0.95 * info.total_variance);
  assert_true(k95 == 1 || acc - info.variances[k95 - 1] < 0.95 * info.total_variance);
  assert_int_equal(k100, info.components);
  printf("PCA: %zu component(s) explain 95%% (%.2f%%)\n", k95, 100 * acc / info.total_variance);
  free(C), free(w), free(c), free(y);
  df_pca_destroy(p);
  free(x);
}

static void test_bad_input(void **state) {
  (void)state;
  float x[6] = {1, 2, 3, 4, 5, 6};
  df_pca *p = NULL;
  assert_int_equal(df_pca_fit(tu_ref_ctx, &(df_pca_desc){x, 1, 6}, &p), DF_ERR_INVALID_ARGUMENT);
  x[4] = NAN;
  assert_int_equal(df_pca_fit(tu_ref_ctx, &(df_pca_desc){x, 2, 3}, &p), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "example 1 value 1"));
  x[4] = 5;
  assert_int_equal(df_pca_fit(tu_ref_ctx, &(df_pca_desc){x, 2, 3}, &p), DF_OK);
  float c[2];
  assert_int_equal(df_pca_project(p, &DF_VIEW(x, sizeof x / sizeof *x), 2, &DF_VIEW_MUT(c, sizeof c / sizeof *c)), DF_ERR_INVALID_ARGUMENT); /* 1 component exists */
  assert_int_equal(df_pca_project(p, &DF_VIEW(x, sizeof x / sizeof *x), 1, &DF_VIEW_MUT(c, sizeof c / sizeof *c)), DF_OK);
  df_pca_destroy(p);
  /* identical examples: no variance, no components */
  float same[6] = {1, 2, 3, 1, 2, 3};
  assert_int_equal(df_pca_fit(tu_ref_ctx, &(df_pca_desc){same, 2, 3}, &p), DF_OK);
  df_pca_info info;
  df_pca_get_info(p, &info);
  assert_int_equal(info.components, 0);
  size_t k;
  assert_int_equal(df_pca_components_for(p, 0.95, &k), DF_OK);
  assert_int_equal(k, 0);
  df_pca_destroy(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_reconstruct_and_variance),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("pca", tests, tu_setup_both, tu_teardown_both);
}
