/* Sparse products on OpenCL (kernels/sparse.cl) against the reference. */
#include "test_util.h"
#include "support/fixtures.h"

#include "solve/spmat.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Documented tolerance: the float kernels' error, relative (L2) to
 * |A| |x|, the scale of a dot product's rounding (the kernels round the
 * values to float): relative to |A x| a small matrix whose products cancel
 * can be off by more (DF_TEST_SEED=228180524848280 failed that way). */
#define TOL 1e-5

#define ctx tu_cl_ctx

/* Random rows x cols matrix, 0..2*avg entries per row (some rows empty),
 * columns ascending, values in [-2, 2]. */
static df_csr random_csr(size_t rows, size_t cols, int avg) {
  df_csr a = {rows, cols, NULL, NULL, NULL};
  a.row_offsets = malloc(sizeof(uint32_t) * (rows + 1));
  size_t cap = rows * (size_t)(2 * avg + 1) + 1;
  a.col_indices = malloc(sizeof(uint32_t) * cap);
  a.values = malloc(sizeof(double) * cap);
  size_t k = 0;
  a.row_offsets[0] = 0;
  for (size_t r = 0; r < rows; ++r) {
    uint32_t len = tu_below((uint32_t)(2 * avg + 1));
    uint32_t c = 0;
    for (uint32_t i = 0; i < len && cols > 0; ++i) {
      c += 1 + tu_below((uint32_t)(cols / (len + 1) + 1));
      if (c > cols) break;
      a.col_indices[k] = c - 1;
      a.values[k] = tu_uniform(-2, 2);
      ++k;
    }
    a.row_offsets[r + 1] = (uint32_t)k;
  }
  return a;
}

/* |a - b| / |scale| (L2). */
static double rel_l2_d(const float *a, const double *b, const double *scale, size_t n) {
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) {
    num += ((double)a[i] - b[i]) * ((double)a[i] - b[i]);
    den += scale[i] * scale[i];
  }
  return sqrt(num) / (den > 0 ? sqrt(den) : 1.0);
}

/* y = |A| |x| (nrhs interleaved). */
static void abs_mul(const df_csr *a, int nrhs, const double *x, double *y) {
  for (size_t r = 0; r < a->rows; ++r)
    for (int c = 0; c < nrhs; ++c) {
      double s = 0;
      for (uint32_t k = a->row_offsets[r]; k < a->row_offsets[r + 1]; ++k)
        s += fabs(a->values[k]) * fabs(x[(size_t)nrhs * a->col_indices[k] + (size_t)c]);
      y[(size_t)nrhs * r + (size_t)c] = s;
    }
}

static void compare(const df_csr *a) {
  df_spmat *m;
  df_status st = df_spmat_create(ctx, a, 1, &m);
  if (st) print_error("%s\n", df_last_error(ctx));
  assert_int_equal(st, DF_OK);
  size_t n = a->cols > 0 ? a->cols : 1;
  float *x = malloc(sizeof(float) * 3 * n);
  double *xd = malloc(sizeof(double) * 3 * n), *yd = malloc(sizeof(double) * 3 * (a->rows + 1)),
         *ya = malloc(sizeof(double) * 3 * (a->rows + 1));
  for (size_t i = 0; i < 3 * a->cols; ++i) xd[i] = x[i] = (float)tu_uniform(-1, 1);
  /* 1 rhs: the first component */
  double *x1 = malloc(sizeof(double) * n);
  float *xf1 = malloc(sizeof(float) * n);
  for (size_t i = 0; i < a->cols; ++i) x1[i] = xf1[i] = x[3 * i];
  float *y = tu_poisoned(a->rows + 1);
  assert_int_equal(df_spmat_mul(m, DF_SPARSE_CSR, 1, xf1, y, NULL), DF_OK);
  df_ref_csr_mul(DF_REF_CSR(a), 1, x1, yd);
  abs_mul(a, 1, x1, ya);
  assert_true(rel_l2_d(y, yd, ya, a->rows) <= TOL);
  free(y);
  df_ref_csr_mul(DF_REF_CSR(a), 3, xd, yd);
  abs_mul(a, 3, xd, ya);
  for (int layout = 0; layout < 2; ++layout) {
    float *y3 = tu_poisoned(3 * a->rows + 1);
    assert_int_equal(df_spmat_mul(m, layout ? DF_SPARSE_ELL : DF_SPARSE_CSR, 3, x, y3, NULL), DF_OK);
    double e = rel_l2_d(y3, yd, ya, 3 * a->rows);
    if (!(e <= TOL)) print_error("rows %zu layout %d: rel L2 %g\n", a->rows, layout, e);
    assert_true(e <= TOL);
    free(y3);
  }
  free(x);
  free(xd);
  free(yd);
  free(ya);
  free(x1);
  free(xf1);
  df_spmat_destroy(m);
}

static void test_random_matrices(void **state) {
  (void)state;
  const size_t sizes[] = {1, 7, 1000, 100003};
  size_t count = tu_small() ? 3 : 4;
  for (size_t i = 0; i < count; ++i) {
    df_csr a = random_csr(sizes[i], sizes[i], 4);
    compare(&a);
    df_csr_free(&a);
    df_csr b = random_csr(sizes[i], sizes[i] + 5, 3); /* rectangular */
    compare(&b);
    df_csr_free(&b);
  }
}

/* The cotan Laplacian of the procedural cylinder, as the solvers will use it. */
static void test_laplacian_matrix(void **state) {
  (void)state;
  df_cylinder c;
  uint32_t rings = tu_small() ? 9 : 201;
  assert_int_equal(df_cylinder_create(rings, 64, 0.5f, 3.0f, 1, 0.0f, &c), DF_OK);
  df_mesh m = {c.vertex_count, c.triangle_count, c.positions, NULL, NULL, c.triangles};
  m.face_offsets = malloc(sizeof(uint32_t) * (c.triangle_count + 1));
  for (size_t f = 0; f <= c.triangle_count; ++f) m.face_offsets[f] = (uint32_t)(3 * f);
  df_csr L;
  assert_int_equal(df_laplacian(NULL, &m, DF_LAPLACIAN_COTAN, &L, NULL), DF_OK);
  compare(&L);
  df_csr_free(&L);
  free(m.face_offsets);
  df_cylinder_free(&c);
}

static void test_bad_arguments(void **state) {
  (void)state;
  df_csr a = random_csr(5, 5, 2);
  df_spmat *m;
  assert_int_equal(df_spmat_create(ctx, &a, 0, &m), DF_OK);
  float x[15] = {0}, y[15];
  assert_int_equal(df_spmat_mul(m, DF_SPARSE_ELL, 3, x, y, NULL), DF_ERR_INVALID_ARGUMENT); /* no ELL copy */
  assert_int_equal(df_spmat_mul(m, DF_SPARSE_ELL, 1, x, y, NULL), DF_ERR_UNSUPPORTED);
  assert_int_equal(df_spmat_mul(m, DF_SPARSE_CSR, 2, x, y, NULL), DF_ERR_UNSUPPORTED);
  df_spmat_destroy(m);
  if (a.row_offsets[5] > 0) {
    a.col_indices[0] = 9;
    assert_int_equal(df_spmat_create(ctx, &a, 0, &m), DF_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(df_last_error(ctx), "column 9 is not below cols 5"));
  }
  df_csr_free(&a);
  df_context *ref = tu_context(DF_BACKEND_REFERENCE, 0);
  df_csr b = random_csr(3, 3, 1);
  assert_int_equal(df_spmat_create(ref, &b, 0, &m), DF_ERR_INVALID_ARGUMENT);
  df_csr_free(&b);
  df_context_destroy(ref);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_random_matrices),
      cmocka_unit_test(test_laplacian_matrix),
      cmocka_unit_test(test_bad_arguments),
  };
  return TU_RUN_GROUP("sparse", tests, tu_setup_cl, tu_teardown_cl);
}
