/* Rigs (fused morph + correctives + skin): the fused kernel against the
 * reference and against the unfused stages (blendshapes then skin) on
 * random rigs (sizes, batches that do and do not fill a work-item's
 * bodies, normals, the CSR influence layout, poisoned outputs), exact
 * special cases, bad input. */
#include "test_util.h"
#include "support/fixtures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


static float *rnd(size_t n, double lo, double hi) {
  float *p = malloc(sizeof(float) * (n ? n : 1));
  for (size_t i = 0; i < n; ++i) p[i] = (float)tu_uniform(lo, hi);
  return p;
}

typedef struct fixture {
  tu_rig rig;
  uint32_t T;
  float *dp, *dn;
  df_rig_desc desc;
} fixture;

static fixture make(size_t n, uint32_t K, uint32_t J, uint32_t T, int normals) {
  fixture f;
  tu_rig_random(&f.rig, n, K, J);
  f.T = T;
  f.dp = rnd(3 * n * T, -0.2, 0.2);
  f.dn = normals ? rnd(3 * n * T, -0.2, 0.2) : NULL;
  f.desc = (df_rig_desc){tu_rig_desc(&f.rig, DF_SKIN_LBS, normals, 0), T, f.dp, f.dn};
  return f;
}

static void drop(fixture *f) {
  tu_rig_free(&f->rig);
  free(f->dp), free(f->dn);
}

static double max_abs_diff(const float *a, const float *b, size_t n) {
  double e = 0;
  for (size_t i = 0; i < n; ++i) e = tu_max(e, fabs((double)a[i] - b[i]));
  return e;
}

static void test_fused_vs_reference_and_unfused(void **state) {
  (void)state;
  const size_t ns_full[] = {1, 37, 2000, 30011}, ns_small[] = {1, 37, 200};
  const size_t *ns = tu_small() ? ns_small : ns_full, nn = tu_small() ? 3 : 4;
  /* 13 and 21: whole groups and a tail for the wide variants (8 bodies a
     work-item per vertex, 16 in vertex blocks: host/skin/rig.c) */
  const size_t batches[] = {1, 3, 8, 13, 21};
  const uint32_t Ks[] = {1, 4, 11}; /* 11: the CSR layout */
  for (int kv = 0; kv < 2; ++kv)
  for (size_t a = 0; a < nn; ++a)
    for (size_t c = 0; c < 3; ++c) {
      const int normals = (a + c) % 2;
      const size_t B = batches[(a + c) % 5];
      const uint32_t T = (uint32_t)(1 + 5 * c), J = 16;
      fixture f = make(ns[a], Ks[c], J, T, normals);
      df_rig *rc, *rr;
      /* both kernel shapes, whatever the device (vertex blocks on CPUs, a
         vertex per work-item elsewhere): a context per shape */
      if (a == 0 && c == 0) tu_cl_ctx_switch("DF_RIG_KERNEL", kv ? "vertex" : "block");
      assert_int_equal(df_rig_create(tu_cl_ctx, &f.desc, &rc), DF_OK);
      assert_int_equal(df_rig_create(tu_ref_ctx, &f.desc, &rr), DF_OK);
      float *w = rnd(B * T, -1, 1), *m = malloc(sizeof(float) * 12 * J * B);
      for (size_t b = 0; b < B; ++b) tu_random_pose(m + 12 * J * b, J, (int)(b % 2));
      for (uint32_t t = 0; t < T; t += 3) /* a target off in every body, skipped */
        for (size_t b = 0; b < B; ++b) w[b * T + t] = 0;
      const size_t out = 3 * f.rig.n * B;
      float *p1 = tu_poisoned(out), *p2 = tu_poisoned(out), *p3 = tu_poisoned(out);
      float *n1 = normals ? tu_poisoned(out) : NULL, *n2 = normals ? tu_poisoned(out) : NULL;
      df_fixture_rig_batch fr1 = {B, w, m, p1, n1}, fr2 = {B, w, m, p2, n2}, fr3 = {B, w, m, p3, NULL};
      assert_int_equal(df_fixture_rig_run(rc, &fr1, 1, DF_SKIN_LBS), DF_OK);
      assert_int_equal(df_fixture_rig_run(rr, &fr2, 1, DF_SKIN_LBS), DF_OK);
      assert_int_equal(df_fixture_rig_run(rc, &fr3, 0, DF_SKIN_LBS), DF_OK);
      double scale = 1;
      for (size_t i = 0; i < out; ++i) scale = fmax(scale, fabs(p2[i]));
      double e_ref = max_abs_diff(p1, p2, out), e_unf = max_abs_diff(p1, p3, out);
      if (!(e_ref <= 2e-5 * scale) || !(e_unf <= 2e-5 * scale))
        fail_msg("n=%zu K=%u T=%u B=%zu %s: fused vs reference %.3g, vs unfused %.3g", f.rig.n, Ks[c], T, B,
                 kv ? "vertex" : "block", e_ref, e_unf);
      if (normals) { /* unit normals agree except where the blended matrix is near singular */
        size_t bad = 0;
        for (size_t i = 0; i < out / 3; ++i) {
          double e = 0, l = 0;
          for (int k = 0; k < 3; ++k) e = tu_max(e, fabs((double)n1[3 * i + k] - n2[3 * i + k])), l += (double)n1[3 * i + k] * n1[3 * i + k];
          if (!(e < 1e-3) || !(fabs(l - 1) < 1e-4)) ++bad;
        }
        if (bad * 200 > out / 3) fail_msg("n=%zu: %zu of %zu normals differ", f.rig.n, bad, out / 3);
      }
      df_rig_info info;
      df_rig_get_info(rc, &info);
      assert_int_equal(info.last_batch, B);
      assert_true(info.last_active < T || T == 1);
      df_rig_destroy(rc), df_rig_destroy(rr);
      free(w), free(m), free(p1), free(p2), free(p3), free(n1), free(n2);
      drop(&f);
    }
  tu_cl_ctx_switch("DF_RIG_KERNEL", NULL);
}

/* A body of a batch equals the same body run alone; all weights 0 and
 * identity matrices give the rest shape; check mode passes. */
static void test_exact_cases(void **state) {
  (void)state;
  fixture f = make(500, 4, 6, 5, 0);
  df_context *check = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_CHECK | DF_CONTEXT_QUIET);
  df_context *ctxs[3] = {tu_ref_ctx, tu_cl_ctx, check};
  const size_t n = f.rig.n, B = 11, J = 6;
  float *w = rnd(B * f.T, -1, 1), *m = malloc(sizeof(float) * 12 * J * B), *p = malloc(12 * n * B), *one = malloc(12 * n);
  for (size_t b = 0; b < B; ++b) tu_random_pose(m + 12 * J * b, (uint32_t)J, 0);
  for (int c = 0; c < 3; ++c) {
    df_rig *r;
    assert_int_equal(df_rig_create(ctxs[c], &f.desc, &r), DF_OK);
    df_fixture_rig_batch fr = {B, w, m, p, NULL};
    assert_int_equal(df_fixture_rig_run(r, &fr, 1, DF_SKIN_LBS), DF_OK);
    for (size_t b = 0; b < B; b += 5) {
      df_fixture_rig_batch single = {1, w + f.T * b, m + 12 * J * b, one, NULL};
      assert_int_equal(df_fixture_rig_run(r, &single, 1, DF_SKIN_LBS), DF_OK);
      assert_memory_equal(one, p + 3 * n * b, 12 * n);
    }
    float zero[5] = {0}, id[72] = {0};
    for (size_t j = 0; j < J; ++j) id[12 * j] = id[12 * j + 5] = id[12 * j + 10] = 1;
    df_fixture_rig_batch rest = {1, zero, id, one, NULL};
    assert_int_equal(df_fixture_rig_run(r, &rest, 1, DF_SKIN_LBS), DF_OK);
    for (size_t i = 0; i < 3 * n; ++i) assert_true(fabs(one[i] - f.rig.positions[i]) <= 1e-6 * (1 + fabs(f.rig.positions[i])));
    df_rig_destroy(r);
  }
  df_context_destroy(check);
  free(w), free(m), free(p), free(one);
  drop(&f);
}

static void test_bad_input(void **state) {
  (void)state;
  fixture f = make(40, 2, 3, 2, 1);
  df_rig *r = NULL;
  f.dp[3 * 40 + 5] = NAN; /* target 1, vertex 1 */
  assert_int_equal(df_rig_create(tu_ref_ctx, &f.desc, &r), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "target 1 position delta of vertex 1"));
  f.dp[3 * 40 + 5] = 0;
  const uint16_t keep = f.rig.joints[3];
  f.rig.joints[3] = 7; /* the skin's own checks apply */
  assert_int_equal(df_rig_create(tu_ref_ctx, &f.desc, &r), DF_ERR_JOINT_INDEX);
  f.rig.joints[3] = keep;
  df_rig_desc d = f.desc;
  d.skin.normals = (df_view){NULL, 0, 0};
  assert_int_equal(df_rig_create(tu_ref_ctx, &d, &r), DF_ERR_INVALID_ARGUMENT); /* normal deltas, no normals */
  d.skin.tangents = (df_view){f.rig.tangents, 40 * 16, 0};
  assert_int_equal(df_rig_create(tu_ref_ctx, &d, &r), DF_ERR_UNSUPPORTED);
  assert_int_equal(df_rig_create(tu_cl_ctx, &f.desc, &r), DF_OK);
  float w[2] = {0.5f, INFINITY}, m[36] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  float *p = tu_poisoned(120);
  df_fixture_rig_batch fr = {1, w, m, p, NULL};
  assert_int_equal(df_fixture_rig_run(r, &fr, 1, DF_SKIN_LBS), DF_ERR_NON_FINITE);
  assert_true(isnan(p[0])); /* nothing written */
  w[1] = 0, m[13] = NAN;
  assert_int_equal(df_fixture_rig_run(r, &fr, 1, DF_SKIN_LBS), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "joint 1 matrix entry 1"));
  fr.count = 0;
  assert_int_equal(df_fixture_rig_run(r, &fr, 1, DF_SKIN_LBS), DF_ERR_INVALID_ARGUMENT);
  df_rig_destroy(r);
  free(p);
  drop(&f);
}

int main(void) {
  setenv("DF_POISON", "1", 1);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_fused_vs_reference_and_unfused),
      cmocka_unit_test(test_exact_cases),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("rig", tests, tu_setup_both, tu_teardown_both);
}
