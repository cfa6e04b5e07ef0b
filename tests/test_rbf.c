/* RBF interpolation: interpolates its centers, reproduces polynomials of
 * its tail's degree, the evaluation kernel against the reference (sizes
 * around the tile, dimensions, outputs, poisoned outputs), bad input. */
#include "test_util.h"

#include "ref/rbf.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static float *random_points(size_t n, uint32_t dim, double lo, double hi) {
  float *p = malloc(sizeof(float) * n * dim);
  for (size_t i = 0; i < n * dim; ++i) p[i] = (float)tu_uniform(lo, hi);
  return p;
}

typedef struct kcase {
  df_rbf_kernel kernel;
  uint32_t power;
  double shape;
  df_rbf_tail tail;
  const char *name;
} kcase;

static const kcase cases[] = {
    {DF_RBF_GAUSSIAN, 0, 3.0, DF_RBF_TAIL_NONE, "gaussian"},
    {DF_RBF_INVERSE_MULTIQUADRIC, 0, 2.0, DF_RBF_TAIL_CONSTANT, "inverse multiquadric"},
    {DF_RBF_POLYHARMONIC, 1, 0, DF_RBF_TAIL_CONSTANT, "r"},
    {DF_RBF_POLYHARMONIC, 3, 0, DF_RBF_TAIL_LINEAR, "r^3"},
    {DF_RBF_POLYHARMONIC_LOG, 2, 0, DF_RBF_TAIL_LINEAR, "thin plate"},
};

static df_rbf_desc desc_of(const kcase *c, uint32_t dim, uint32_t m, size_t k, const float *centers, const float *values) {
  df_rbf_desc d = {0};
  d.dim = dim, d.outputs = m, d.center_count = k, d.centers = centers, d.values = values;
  d.kernel = c->kernel, d.power = c->power, d.shape = c->shape, d.tail = c->tail;
  return d;
}

static double rel_err(const float *a, const float *b, size_t n) {
  double e = 0, s = 1e-30;
  for (size_t i = 0; i < n; ++i) e = tu_max(e, fabs((double)a[i] - b[i])), s = tu_max(s, fabs(b[i]));
  return e / s;
}

static void test_interpolates_centers(void **state) {
  (void)state;
  const uint32_t dim = 3, m = 3;
  const size_t K = 200;
  float *c = random_points(K, dim, -1, 1), *v = random_points(K, m, -1, 1), *out = malloc(sizeof(float) * K * m);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k)
    for (int b = 0; b < 2; ++b) {
      df_rbf_desc d = desc_of(&cases[k], dim, m, K, c, v);
      df_rbf *r;
      df_status st = df_rbf_fit(ctxs[b], &d, &r);
      if (st) fail_msg("%s: %s", cases[k].name, df_last_error(ctxs[b]));
      assert_int_equal(df_rbf_run(r, &(df_rbf_input){K, DF_VIEW(c, K * dim)}, &(df_rbf_output){DF_VIEW_MUT(out, K * m)}), DF_OK);
      df_rbf_info info;
      df_rbf_get_info(r, &info);
      double e = rel_err(out, v, K * m);
      printf("%-20s %-9s: at the centers max error %.2e (relative to max |f|), rcond %.2e, evaluation condition %.3g\n",
             cases[k].name, b ? "opencl" : "reference", e, info.rcond, info.eval_condition);
      assert_true(info.rcond > 0 && info.rcond <= 1 && info.eval_condition >= 1);
      /* double evaluation: 1e-6; float: 1e-6 x the cancellation the expansion carries */
      assert_true(e < 1e-6 * (b == 1 ? info.eval_condition : 1.0));
      df_rbf_destroy(r);
    }
  free(c), free(v), free(out);
}

/* Values from a polynomial of the tail's degree: the fit reproduces it
 * everywhere (the RBF part vanishes), checked at random points among the
 * centers. */
static void test_reproduces_polynomials(void **state) {
  (void)state;
  const uint32_t dim = 2, m = 2;
  const size_t K = 60, Q = 500;
  /* queries inside the centers' box: beyond it r^3 grows and the fit's
   * rounding (weights ~ eps / rcond instead of 0) is amplified with it */
  float *c = random_points(K, dim, -1, 1), *q = random_points(Q, dim, -1, 1);
  float *v = malloc(sizeof(float) * K * m), *out = malloc(sizeof(float) * Q * m), *want = malloc(sizeof(float) * Q * m);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
    if (cases[k].tail == DF_RBF_TAIL_NONE) continue;
    int linear = cases[k].tail == DF_RBF_TAIL_LINEAR;
    for (size_t i = 0; i < K; ++i) { /* f = (0.5 + 2x - y, -1 + 3y) or constants */
      const float *x = c + dim * i;
      v[m * i] = linear ? 0.5f + 2 * x[0] - x[1] : 0.5f;
      v[m * i + 1] = linear ? -1.0f + 3 * x[1] : -1.0f;
    }
    for (size_t i = 0; i < Q; ++i) {
      const float *x = q + dim * i;
      want[m * i] = linear ? 0.5f + 2 * x[0] - x[1] : 0.5f;
      want[m * i + 1] = linear ? -1.0f + 3 * x[1] : -1.0f;
    }
    for (int b = 0; b < 2; ++b) {
      df_rbf_desc d = desc_of(&cases[k], dim, m, K, c, v);
      df_rbf *r;
      assert_int_equal(df_rbf_fit(ctxs[b], &d, &r), DF_OK);
      assert_int_equal(df_rbf_run(r, &(df_rbf_input){Q, DF_VIEW(q, Q * dim)}, &(df_rbf_output){DF_VIEW_MUT(out, Q * m)}), DF_OK);
      double e = rel_err(out, want, Q * m);
      df_rbf_info info;
      df_rbf_get_info(r, &info);
      printf("%-20s %-9s: polynomial of degree %d reproduced away from the centers to %.2e (rcond %.2e)\n", cases[k].name,
             b ? "opencl" : "reference", linear, e, info.rcond);
      /* in exact arithmetic the RBF weights vanish; numerically they are
       * about eps / rcond, times phi at the queries (r^3 reaches ~23 here) */
      double tol = fmax(b ? 1e-5 : 1e-6, 1e-13 / info.rcond);
      if (!(e < tol)) fail_msg("%s: error %.3g above %.3g", cases[k].name, e, tol);
      df_rbf_destroy(r);
    }
  }
  free(c), free(q), free(v), free(out), free(want);
}

/* |r phi'(r)|: how a relative error in the distance r shows in phi (the
 * Gaussian's 2 (e r)^2 is 44 at r = 2.2: far from a center its float
 * value carries tens of ulps from r alone). */
static double r_dphi(const kcase *kc, double r) {
  double er2 = (kc->shape * r) * (kc->shape * r);
  switch (kc->kernel) {
    case DF_RBF_GAUSSIAN: return 2 * er2 * exp(-er2);
    case DF_RBF_INVERSE_MULTIQUADRIC: return er2 / pow(1 + er2, 1.5);
    case DF_RBF_POLYHARMONIC: return kc->power * pow(r, kc->power);
    default: return r > 0 ? pow(r, kc->power) * fabs(kc->power * log(r) + 1) : 0;
  }
}

/* The rounding bound of a float evaluation of s(q), output o: the sum of
 * nc terms w_k phi(r_k) adds at most (nc + 16) ulps of sum |w_k phi|
 * (recursive summation, phi's own few ulps), and phi's argument is off:
 * r^2 by dim + 2 ulps relative (differences, squares, their sum), and the
 * kernels' (e r)^2 by two more (e^2 and the product), i.e. r by
 * (dim + 4) / 2, which phi amplifies by |r phi'|; each tail term carries
 * a few ulps of itself. A real bug (a wrong kernel, a term counted twice) is off
 * by a fraction of the value, thousands of times more. */
static double rounding_bound(const kcase *kc, uint32_t dim, uint32_t m, size_t nc, const float *c, const double *w,
                             const double *t, const float *q, uint32_t o) {
  double tail = fabs(t[o]);
  for (uint32_t d = 0; kc->tail == DF_RBF_TAIL_LINEAR && d < dim; ++d) tail += fabs(t[(1 + d) * m + o] * q[d]);
  double sum = 0, dist = 0;
  for (size_t k = 0; k < nc; ++k) {
    double r2 = 0;
    for (uint32_t d = 0; d < dim; ++d) r2 += ((double)q[d] - c[k * dim + d]) * ((double)q[d] - c[k * dim + d]);
    sum += fabs(w[k * m + o] * df_ref_rbf_phi((int)kc->kernel, (int)kc->power, kc->shape, sqrt(r2)));
    dist += fabs(w[k * m + o]) * r_dphi(kc, sqrt(r2));
  }
  return 0x1p-24 * ((double)(nc + 16) * (sum + tail) + 0.5 * (dim + 4) * dist);
}

static void kernel_vs_reference(const char *variant) {
  const size_t qs_full[] = {1, 63, 64, 65, 1000, 10007}, qs_small[] = {1, 63, 65, 300};
  const size_t *qs = tu_small() ? qs_small : qs_full, nq = tu_small() ? 4 : 6;
  const size_t ks[] = {1, 65, 300};
  const uint32_t dims[] = {1, 2, 3, 7}, ms[] = {1, 3, 5};
  double worst = 0;
  char worst_at[160] = "";
  for (size_t kk = 0; kk < sizeof cases / sizeof cases[0]; ++kk) /* every kernel on every shape */
    for (size_t a = 0; a < nq; ++a)
      for (size_t b = 0; b < 3; ++b) {
        /* under Oclgrind (small sizes) the diagonal and one more pair per
           kernel: 1, odd, past the tile and the largest size all still run */
        if (tu_small() && b != a % 3 && !(a == 3 && b == 0)) continue;
        uint32_t dim = dims[(a + b + kk) % 4], m = ms[(a + 2 * b) % 3];
        const kcase *kc = &cases[kk];
        size_t nc = ks[b];
        if (nc < (kc->tail == DF_RBF_TAIL_LINEAR ? dim + 1u : 1u)) nc = dim + 1u; /* enough centers for the tail */
        float *c = random_points(nc, dim, -1, 1), *v = random_points(nc, m, -1, 1), *q = random_points(qs[a], dim, -1.5, 1.5);
        df_rbf_desc d = desc_of(kc, dim, m, nc, c, v);
        d.smoothing = 1e-6; /* keeps random point sets well posed; the comparison is of the evaluation */
        df_rbf *rc, *rr;
        assert_int_equal(df_rbf_fit(tu_cl_ctx, &d, &rc), DF_OK);
        assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &rr), DF_OK);
        float *o1 = tu_poisoned(qs[a] * m), *o2 = tu_poisoned(qs[a] * m);
        assert_int_equal(df_rbf_run(rc, &(df_rbf_input){qs[a], DF_VIEW(q, qs[a] * dim)}, &(df_rbf_output){DF_VIEW_MUT(o1, (qs[a]) * m)}), DF_OK);
        assert_int_equal(df_rbf_run(rr, &(df_rbf_input){qs[a], DF_VIEW(q, qs[a] * dim)}, &(df_rbf_output){DF_VIEW_MUT(o2, (qs[a]) * m)}), DF_OK);
        double *w = malloc(sizeof(double) * nc * m), *t = malloc(sizeof(double) * (1 + dim) * m);
        assert_int_equal(df_rbf_get_weights(rc, w, t), DF_OK);
        for (size_t i = 0; i < qs[a]; ++i)
          for (uint32_t o = 0; o < m; ++o) {
            double tol = rounding_bound(kc, dim, m, nc, c, w, t, q + i * dim, o) + 1e-35;
            double e = fabs((double)o1[i * m + o] - o2[i * m + o]);
            if (!(e <= tol))
              fail_msg("%s kernel, %s, %zu queries x %zu centers, dim %u, %u outputs: query %zu output %u: "
                       "%.9g against %.9g, error %.3g above the rounding bound %.3g",
                       variant, kc->name, qs[a], nc, dim, m, i, o, o1[i * m + o], o2[i * m + o], e, tol);
            if (e / tol > worst) {
              worst = e / tol;
              snprintf(worst_at, sizeof worst_at, "%s, %zu centers, dim %u, value %.3g", kc->name, nc, dim,
                       o2[i * m + o]);
            }
          }
        df_rbf_destroy(rc), df_rbf_destroy(rr);
        free(c), free(v), free(q), free(o1), free(o2), free(w), free(t);
      }
  printf("%s kernel: worst error %.3f of the rounding bound (%s)\n", variant, worst, worst_at);
}

/* Both kernels: the float8 one (CPU devices) and the tiled one. */
static void test_kernel_vs_reference(void **state) {
  (void)state;
  const char *variants[] = {"vec8", "tiled"};
  for (int v = 0; v < 2; ++v) {
    tu_cl_ctx_switch("DF_RBF_KERNEL", variants[v]);
    kernel_vs_reference(variants[v]);
  }
  tu_cl_ctx_switch("DF_RBF_KERNEL", NULL);
}

static void test_bad_input(void **state) {
  (void)state;
  const uint32_t dim = 3;
  float c[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 0, 0}, v[4] = {1, 2, 3, 4};
  df_rbf *r = NULL;
  df_rbf_desc d = desc_of(&cases[0], dim, 1, 4, c, v);
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "centers 1 and 3 coincide"));
  assert_null(r);
  d.smoothing = 0.1; /* least squares through the repeated point */
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_OK);
  df_rbf_destroy(r);
  c[9] = 0.5f, c[10] = 0.5f, c[11] = 0.5f;
  d = desc_of(&cases[4], dim, 1, 4, c, v);
  d.tail = DF_RBF_TAIL_NONE; /* thin plate without its linear tail */
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "order 2: it needs a polynomial tail of degree >= 1"));
  d.kernel = DF_RBF_POLYHARMONIC, d.power = 5, d.tail = DF_RBF_TAIL_LINEAR;
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_UNSUPPORTED);
  d.power = 2;
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "needs an odd k"));
  /* four coplanar centers cannot carry a linear tail in 3D: singular */
  float flat[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0};
  d = desc_of(&cases[4], dim, 1, 4, flat, v);
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "singular to working precision"));
  d = desc_of(&cases[0], dim, 1, 4, c, v);
  d.shape = 0;
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  d.shape = 1;
  v[2] = NAN;
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_NON_FINITE);
  v[2] = 3;
  d.dim = 17;
  assert_int_equal(df_rbf_fit(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT);
  d.dim = 3;
  assert_int_equal(df_rbf_fit(tu_cl_ctx, &d, &r), DF_OK);
  float q[3] = {0, INFINITY, 0}, o;
  assert_int_equal(df_rbf_run(r, &(df_rbf_input){1, DF_VIEW(q, sizeof q / sizeof *q)}, &(df_rbf_output){DF_VIEW_MUT(&o, 1)}), DF_ERR_NON_FINITE);
  df_rbf_destroy(r);
}

int main(void) {
  setenv("DF_POISON", "1", 1); /* device outputs filled with NaN before every kernel (cl/dfcl.h) */
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_interpolates_centers),
      cmocka_unit_test(test_reproduces_polynomials),
      cmocka_unit_test(test_kernel_vs_reference),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("rbf", tests, tu_setup_both, tu_teardown_both);
}
