/* Blendshapes: the kernels against the reference (sizes, dense and sparse
 * targets, zero weights, normals, poisoned outputs), exact special cases,
 * bad input. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct set {
  size_t n;
  uint32_t T;
  float *base_p, *base_n;
  float **dp, **dn, **sp, **sn;
  uint32_t **idx;
  size_t *count;
  df_blendshape_target *targets;
} set;

static float *rnd(size_t n, double lo, double hi) {
  float *p = malloc(sizeof(float) * (n ? n : 1));
  for (size_t i = 0; i < n; ++i) p[i] = (float)tu_uniform(lo, hi);
  return p;
}

/* T targets, every third one sparse (about a tenth of the vertices, and at
 * least min_sparse of them while n allows: test_bad_input needs two entries
 * to repeat one; elsewhere an empty sparse target is a case worth drawing). */
static set make_set(size_t n, uint32_t T, int normals, size_t min_sparse) {
  set s = {n, T, rnd(3 * n, -1, 1), NULL, calloc(T, sizeof(float *)), calloc(T, sizeof(float *)), calloc(T, sizeof(float *)),
           calloc(T, sizeof(float *)), calloc(T, sizeof(uint32_t *)), calloc(T, sizeof(size_t)), calloc(T ? T : 1, sizeof(df_blendshape_target))};
  if (normals) {
    s.base_n = rnd(3 * n, -1, 1);
    for (size_t i = 0; i < n; ++i) {
      float *v = s.base_n + 3 * i;
      double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + 1e-3;
      for (int c = 0; c < 3; ++c) v[c] = (float)(v[c] / l);
    }
  }
  for (uint32_t t = 0; t < T; ++t) {
    if (t % 3 == 2) {
      size_t c = 0;
      s.idx[t] = malloc(sizeof(uint32_t) * (n ? n : 1));
      for (int first = 1; first || (c < min_sparse && c < n); first = 0) {
        c = 0;
        for (size_t v = 0; v < n; ++v)
          if (tu_below(10) == 0) s.idx[t][c++] = (uint32_t)v;
      }
      s.count[t] = c;
      s.sp[t] = rnd(3 * c, -0.3, 0.3);
      if (normals) s.sn[t] = rnd(3 * c, -0.2, 0.2);
      s.targets[t] = (df_blendshape_target){NULL, NULL, c, s.idx[t], s.sp[t], s.sn[t]};
    } else {
      s.dp[t] = rnd(3 * n, -0.3, 0.3);
      if (normals) s.dn[t] = rnd(3 * n, -0.2, 0.2);
      s.targets[t] = (df_blendshape_target){s.dp[t], s.dn[t], 0, NULL, NULL, NULL};
    }
  }
  return s;
}

static void free_set(set *s) {
  for (uint32_t t = 0; t < s->T; ++t) free(s->dp[t]), free(s->dn[t]), free(s->sp[t]), free(s->sn[t]), free(s->idx[t]);
  free(s->dp), free(s->dn), free(s->sp), free(s->sn), free(s->idx), free(s->count), free(s->targets), free(s->base_p), free(s->base_n);
}

static df_blendshapes_desc desc_of(const set *s) {
  df_blendshapes_desc d = {s->n, s->T, s->base_p, s->base_n, s->targets};
  return d;
}

static void test_kernel_vs_reference(void **state) {
  (void)state;
  const size_t ns_full[] = {1, 7, 1000, 100003}, ns_small[] = {1, 7, 300};
  const size_t *ns = tu_small() ? ns_small : ns_full, nn = tu_small() ? 3 : 4;
  const uint32_t Ts[] = {1, 4, 13};
  for (size_t a = 0; a < nn; ++a)
    for (size_t b = 0; b < 3; ++b) {
      int normals = (a + b) % 2;
      set s = make_set(ns[a], Ts[b], normals, 0);
      df_blendshapes_desc d = desc_of(&s);
      df_blendshapes *bc, *br;
      assert_int_equal(df_blendshapes_create(tu_cl_ctx, &d, &bc), DF_OK);
      assert_int_equal(df_blendshapes_create(tu_ref_ctx, &d, &br), DF_OK);
      float *w = rnd(s.T, -1, 1);
      for (uint32_t t = 0; t < s.T; t += 4) w[t] = 0; /* some targets off */
      float *p1 = tu_poisoned(3 * s.n), *p2 = tu_poisoned(3 * s.n), *n1 = normals ? tu_poisoned(3 * s.n) : NULL,
            *n2 = normals ? tu_poisoned(3 * s.n) : NULL;
      assert_int_equal(df_blendshapes_run(bc, &(df_blendshapes_input){DF_VIEW(w, s.T)}, &(df_blendshapes_output){DF_VIEW_MUT(p1, 3 * s.n), DF_VIEW_MUT(n1, 3 * s.n)}), DF_OK);
      assert_int_equal(df_blendshapes_run(br, &(df_blendshapes_input){DF_VIEW(w, s.T)}, &(df_blendshapes_output){DF_VIEW_MUT(p2, 3 * s.n), DF_VIEW_MUT(n2, 3 * s.n)}), DF_OK);
      double ep = tu_rel_l2(p1, p2, 3 * s.n), en = normals ? tu_rel_l2(n1, n2, 3 * s.n) : 0;
      if (!(ep < 1e-6) || !(en < 1e-6)) fail_msg("n=%zu T=%u normals=%d: positions %.3g normals %.3g", s.n, s.T, normals, ep, en);
      if (normals)
        for (size_t i = 0; i < s.n; ++i) {
          double l = sqrt(n1[3 * i] * n1[3 * i] + n1[3 * i + 1] * n1[3 * i + 1] + n1[3 * i + 2] * n1[3 * i + 2]);
          assert_true(fabs(l - 1) < 1e-5 || l == 0);
        }
      df_blendshapes_info info;
      df_blendshapes_get_info(bc, &info);
      assert_true(info.last_active <= info.dense_targets);
      df_blendshapes_destroy(bc), df_blendshapes_destroy(br);
      free(w), free(p1), free(p2), free(n1), free(n2);
      free_set(&s);
    }
}

static void test_exact_cases(void **state) {
  (void)state;
  set s = make_set(500, 5, 0, 0);
  df_blendshapes_desc d = desc_of(&s);
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int b = 0; b < 2; ++b) {
    df_blendshapes *bs;
    assert_int_equal(df_blendshapes_create(ctxs[b], &d, &bs), DF_OK);
    float w[5] = {0}, *p = malloc(12 * s.n);
    assert_int_equal(df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, sizeof w / sizeof *w)}, &(df_blendshapes_output){DF_VIEW_MUT(p, 3 * s.n), {0}}), DF_OK);
    assert_memory_equal(p, s.base_p, 12 * s.n); /* all weights 0: the base, bit for bit */
    w[1] = 1; /* one dense target at weight 1 */
    assert_int_equal(df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, sizeof w / sizeof *w)}, &(df_blendshapes_output){DF_VIEW_MUT(p, 3 * s.n), {0}}), DF_OK);
    for (size_t i = 0; i < 3 * s.n; ++i) assert_true(p[i] == s.base_p[i] + s.dp[1][i]);
    w[1] = 0, w[2] = 1; /* one sparse target: only its vertices move */
    assert_int_equal(df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, sizeof w / sizeof *w)}, &(df_blendshapes_output){DF_VIEW_MUT(p, 3 * s.n), {0}}), DF_OK);
    size_t k = 0;
    for (size_t v = 0; v < s.n; ++v) {
      int in = k < s.count[2] && s.idx[2][k] == v;
      for (int c = 0; c < 3; ++c)
        assert_true(p[3 * v + (size_t)c] == (in ? s.base_p[3 * v + (size_t)c] + s.sp[2][3 * k + (size_t)c] : s.base_p[3 * v + (size_t)c]));
      k += in;
    }
    df_blendshapes_destroy(bs);
    free(p);
  }
  free_set(&s);
}

static void test_bad_input(void **state) {
  (void)state;
  set s = make_set(50, 3, 1, 2);
  df_blendshapes_desc d = desc_of(&s);
  df_blendshapes *bs = NULL;
  s.dp[0][7] = NAN;
  assert_int_equal(df_blendshapes_create(tu_ref_ctx, &d, &bs), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "target 0 position delta[2][1] is not finite"));
  s.dp[0][7] = 0;
  assert_true(s.count[2] >= 2);
  uint32_t keep = s.idx[2][0];
  s.idx[2][0] = s.idx[2][1];
  assert_int_equal(df_blendshapes_create(tu_ref_ctx, &d, &bs), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "appears twice"));
  s.idx[2][0] = 999;
  assert_int_equal(df_blendshapes_create(tu_ref_ctx, &d, &bs), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "vertex 999 is not below 50"));
  s.idx[2][0] = keep;
  d.base_normals = NULL; /* normal deltas without base normals */
  assert_int_equal(df_blendshapes_create(tu_ref_ctx, &d, &bs), DF_ERR_INVALID_ARGUMENT);
  d.base_normals = s.base_n;
  assert_int_equal(df_blendshapes_create(tu_cl_ctx, &d, &bs), DF_OK);
  float w[3] = {0, NAN, 0}, *p = malloc(12 * s.n);
  assert_int_equal(df_blendshapes_run(bs, &(df_blendshapes_input){DF_VIEW(w, sizeof w / sizeof *w)}, &(df_blendshapes_output){DF_VIEW_MUT(p, 3 * s.n), {0}}), DF_ERR_NON_FINITE);
  df_blendshapes_destroy(bs);
  free(p);
  free_set(&s);
}

int main(void) {
  setenv("DF_POISON", "1", 1); /* device outputs filled with NaN before every kernel (cl/dfcl.h) */
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_kernel_vs_reference),
      cmocka_unit_test(test_exact_cases),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("blendshape", tests, tu_setup_both, tu_teardown_both);
}
