/* Facial rigs: ARKit name matching (known, unknown, duplicate), the rig
 * through glTF and back, evaluation on both backends, and fitting that
 * recovers known weights from synthetic targets (every vertex, a landmark
 * subset, weights on their bounds, with noise), plus the fits that must be
 * refused. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static void test_arkit_names(void **state) {
  (void)state;
  assert_string_equal(df_arkit_name(0), "eyeBlinkLeft");
  assert_string_equal(df_arkit_name(51), "tongueOut");
  assert_null(df_arkit_name(52));
  uint32_t ai;
  assert_int_equal(df_arkit_find("JAWOPEN", &ai), DF_OK);
  assert_int_equal(ai, 17);
  assert_int_equal(df_arkit_find("jawOpen", &ai), DF_OK);
  assert_int_equal(ai, 17);
  assert_int_equal(df_arkit_find("jaw_open", &ai), DF_ERR_INVALID_ARGUMENT);
  assert_int_equal(ai, DF_ARKIT_COUNT);
  /* all 52 distinct */
  for (uint32_t i = 0; i < DF_ARKIT_COUNT; ++i) {
    assert_int_equal(df_arkit_find(df_arkit_name(i), &ai), DF_OK);
    assert_int_equal(ai, i);
  }
  const size_t n = 4;
  float base[12] = {0}, d[36] = {0};
  const char *names[3] = {"mouthSmileLeft", "myCustomShape", "MouthSmileLeft"};
  df_face_desc desc = {n, base, 0, NULL, 3, d, names};
  df_face *f = NULL;
  assert_int_equal(df_face_create(tu_ref_ctx, &desc, &f), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "expressions 0 and 2 are both 'mouthSmileLeft'"));
  names[2] = "browInnerUp";
  assert_int_equal(df_face_create(tu_ref_ctx, &desc, &f), DF_OK);
  df_face_info in;
  df_face_get_info(f, &in);
  assert_int_equal(in.unknown_names, 1);
  assert_int_equal(in.first_unknown, 1);
  assert_int_equal(in.arkit_index[0], 23);
  assert_int_equal(in.arkit_index[2], 43);
  assert_string_equal(in.expression_names[1], "myCustomShape");
  df_face_destroy(f);
  d[20] = NAN; /* expression 1, vertex 2 */
  assert_int_equal(df_face_create(tu_ref_ctx, &desc, &f), DF_ERR_NON_FINITE);
}

/* The synthetic rig written as glTF and read back gives the same face. */
static void test_gltf_round_trip(void **state) {
  (void)state;
  df_face *f, *g;
  df_morph_mesh mm;
  assert_int_equal(df_face_synthetic(tu_ref_ctx, &(df_face_synthetic_options){12, 6}, &f, &mm), DF_OK);
  char path[] = "/tmp/df_test_face_XXXXXX.glb";
  int fd = mkstemps(path, 4);
  assert_true(fd >= 0);
  close(fd);
  assert_int_equal(df_morph_mesh_write_gltf(tu_ref_ctx, path, &mm), DF_OK);
  df_gltf *gl;
  assert_int_equal(df_gltf_read(tu_cl_ctx, path, &gl), DF_OK);
  assert_int_equal(df_face_from_gltf(tu_cl_ctx, gl, 0, &g), DF_OK);
  df_face_info a, b;
  df_face_get_info(f, &a), df_face_get_info(g, &b);
  assert_int_equal(b.identity_count, 6);
  assert_int_equal(b.expression_count, DF_ARKIT_COUNT);
  assert_int_equal(b.unknown_names, 0);
  for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) assert_int_equal(b.arkit_index[j], (int)j);
  float beta[6] = {1, -0.5f, 0.3f, 0, 0, 2}, theta[DF_ARKIT_COUNT];
  for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) theta[j] = (float)(j % 5) / 4;
  float *p = malloc(12 * a.vertex_count), *q = tu_poisoned(3 * a.vertex_count);
  assert_int_equal(df_face_run(f, &(df_face_input){DF_VIEW(beta, sizeof beta / sizeof *beta), DF_VIEW(theta, sizeof theta / sizeof *theta)}, &(df_face_output){DF_VIEW_MUT(p, 3 * a.vertex_count)}), DF_OK);
  assert_int_equal(df_face_run(g, &(df_face_input){DF_VIEW(beta, sizeof beta / sizeof *beta), DF_VIEW(theta, sizeof theta / sizeof *theta)}, &(df_face_output){DF_VIEW_MUT(q, 3 * a.vertex_count)}), DF_OK);
  for (size_t i = 0; i < 3 * a.vertex_count; ++i) assert_true(fabs(p[i] - q[i]) < 1e-6);
  free(p), free(q);
  df_face_destroy(f), df_face_destroy(g), df_gltf_destroy(gl);
  df_morph_mesh_free(&mm);
  remove(path);
}

typedef struct truth {
  float beta[8], theta[DF_ARKIT_COUNT];
} truth;

static truth random_truth(uint32_t nb) {
  truth t;
  for (uint32_t i = 0; i < nb; ++i) t.beta[i] = (float)tu_uniform(-1.5, 1.5);
  for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) {
    uint32_t r = tu_below(4);
    t.theta[j] = r == 0 ? 0.0f : r == 1 ? 1.0f : (float)tu_uniform(0.05, 0.95); /* some on their bounds */
  }
  return t;
}

static void test_fit_recovers_weights(void **state) {
  (void)state;
  df_context *ctxs[2] = {tu_ref_ctx, tu_cl_ctx};
  for (int c = 0; c < 2; ++c) {
    const uint32_t nb = 5;
    df_face *f;
    assert_int_equal(df_face_synthetic(ctxs[c], &(df_face_synthetic_options){24, nb}, &f, NULL), DF_OK);
    df_face_info in;
    df_face_get_info(f, &in);
    const size_t n = in.vertex_count;
    truth t = random_truth(nb);
    float *y = malloc(12 * n), beta[8], theta[DF_ARKIT_COUNT];
    assert_int_equal(df_face_run(f, &(df_face_input){DF_VIEW(t.beta, nb), DF_VIEW(t.theta, DF_ARKIT_COUNT)}, &(df_face_output){DF_VIEW_MUT(y, 3 * n)}), DF_OK);
    /* every vertex */
    df_face_fit_report rep;
    assert_int_equal(df_face_fit(f, y, NULL, beta, theta, &rep), DF_OK);
    double e = 0;
    for (uint32_t i = 0; i < nb; ++i) e = tu_max(e, fabs(beta[i] - t.beta[i]));
    for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) e = tu_max(e, fabs(theta[j] - t.theta[j]));
    if (!(e < 2e-3) || !rep.converged) fail_msg("backend %d, all vertices: weights off by %.3g (%u iterations, converged %d)", c, e, rep.iterations, rep.converged);
    assert_true(rep.rms < 1e-6);
    assert_true(rep.at_lower + rep.at_upper > 0);
    /* 150 landmarks on a regular subset */
    uint32_t lm[150];
    float *yl = malloc(12 * 150);
    for (size_t l = 0; l < 150; ++l) {
      lm[l] = (uint32_t)((l * 7919) % n);
      memcpy(yl + 3 * l, y + 3 * lm[l], 12);
    }
    df_face_fit_options o = {.landmarks = lm, .landmark_count = 150};
    assert_int_equal(df_face_fit(f, yl, &o, beta, theta, &rep), DF_OK);
    e = 0;
    for (uint32_t i = 0; i < nb; ++i) e = tu_max(e, fabs(beta[i] - t.beta[i]));
    for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) e = tu_max(e, fabs(theta[j] - t.theta[j]));
    if (!(e < 5e-3)) fail_msg("backend %d, 150 landmarks: weights off by %.3g", c, e);
    /* noise of 1e-4 (a hundredth of an expression's reach): bounds hold, close weights */
    for (size_t i = 0; i < 3 * 150; ++i) yl[i] += (float)tu_uniform(-1e-4, 1e-4);
    o.expression_regularization = 1e-6, o.identity_regularization = 1e-6;
    assert_int_equal(df_face_fit(f, yl, &o, beta, theta, &rep), DF_OK);
    for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) assert_true(theta[j] >= 0 && theta[j] <= 1);
    for (uint32_t i = 0; i < nb; ++i) assert_true(fabs(beta[i]) <= 3);
    assert_true(rep.rms < 2e-4);
    free(y), free(yl);
    df_face_destroy(f);
  }
}

static void test_fit_refusals(void **state) {
  (void)state;
  df_face *f;
  assert_int_equal(df_face_synthetic(tu_cl_ctx, &(df_face_synthetic_options){10, 4}, &f, NULL), DF_OK);
  float y[60] = {0}, beta[4], theta[DF_ARKIT_COUNT];
  uint32_t lm[20];
  for (uint32_t l = 0; l < 20; ++l) lm[l] = 5 * l;
  df_face_fit_options o = {.landmarks = lm, .landmark_count = 10}; /* 30 equations, 56 unknowns */
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "10 landmarks give 30 equations for 56 unknowns"));
  o.identity_regularization = 0.1; /* still not every channel */
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  o.expression_regularization = 0.1; /* regularized: a result within bounds */
  df_face_fit_report rep;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, &rep), DF_OK);
  for (uint32_t j = 0; j < DF_ARKIT_COUNT; ++j) assert_true(theta[j] >= 0 && theta[j] <= 1);
  lm[3] = lm[2];
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "landmarks 2 and 3 are both vertex 10"));
  lm[3] = 100000;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  lm[3] = 15;
  /* a negative or non-finite identity bound, an unknown flag */
  o.identity_bound = -1;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "identity_bound -1 must be finite and >= 0"));
  o.identity_bound = NAN;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  o.identity_bound = 0, o.flags = 0x8;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_cl_ctx), "unknown flags 0x8"));
  /* held identity: exactly 0 */
  o.flags = DF_FACE_FIT_HOLD_IDENTITY;
  for (int i = 0; i < 60; ++i) y[i] = 0.01f * (float)(i % 7);
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_OK);
  for (int i = 0; i < 4; ++i) assert_true(beta[i] == 0);
  o.flags = 0;
  y[7] = NAN;
  assert_int_equal(df_face_fit(f, y, &o, beta, theta, NULL), DF_ERR_NON_FINITE);
  df_face_destroy(f);
  /* two identical channels: singular without regularization */
  float base[12] = {0}, d[24] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
  memcpy(d + 12, d, 48);
  df_face_desc desc = {4, base, 0, NULL, 2, d, NULL};
  assert_int_equal(df_face_create(tu_ref_ctx, &desc, &f), DF_OK);
  assert_int_equal(df_face_fit(f, base, NULL, NULL, theta, NULL), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "singular"));
  df_face_destroy(f);
}

int main(void) {
  setenv("DF_POISON", "1", 1);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_arkit_names),
      cmocka_unit_test(test_gltf_round_trip),
      cmocka_unit_test(test_fit_recovers_weights),
      cmocka_unit_test(test_fit_refusals),
  };
  return TU_RUN_GROUP("face", tests, tu_setup_both, tu_teardown_both);
}
