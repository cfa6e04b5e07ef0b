/* Weights and bones from examples (df_fit_skin): exact LBS examples are
 * recovered (error, weights and transforms, up to the bones' order), a
 * bend LBS cannot reproduce reaches a stated error, the result does not
 * depend on the thread count, and bad input is named. Both backends. */
#include "test_util.h"
#include "core/internal.h" /* df_host_threads_set */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { RINGS = 30, SEGMENTS = 16, BONES = 3, EXAMPLES = 12 };

typedef struct truth {
  df_mesh mesh;
  size_t n;
  uint16_t joints[RINGS * SEGMENTS * 2];
  float weights[RINGS * SEGMENTS * 2];
  float mats[EXAMPLES * BONES * 12];
  float *examples; /* EXAMPLES x n x 3 */
} truth;

/* A tube along y with three bones (bottom, middle, top), weights ramping
 * between neighbours (two influences), posed by random rigid motions. */
static void make_truth(truth *t, int lbs, double max_angle) {
  t->mesh = tu_tube(RINGS, SEGMENTS);
  t->n = t->mesh.vertex_count;
  for (size_t i = 0; i < t->n; ++i) {
    double y = t->mesh.positions[3 * i + 1] / 2.0 * (BONES - 1); /* 0..2 */
    int b = y >= BONES - 1 ? BONES - 2 : (int)floor(y);
    double f = y - b;
    /* a plateau of 1 around each bone, a ramp between */
    double w = f < 0.3 ? 1 : f > 0.7 ? 0 : 1 - (f - 0.3) / 0.4;
    t->joints[2 * i] = (uint16_t)b, t->joints[2 * i + 1] = (uint16_t)(b + 1);
    t->weights[2 * i] = (float)w, t->weights[2 * i + 1] = (float)(1 - w);
  }
  for (int e = 0; e < EXAMPLES; ++e)
    for (int b = 0; b < BONES; ++b) {
      float *m = t->mats + 12 * (e * BONES + b);
      if (max_angle > 0) { /* a turn about a random axis through the bone's joint, as animation has */
        float axis[3] = {(float)tu_uniform(-1, 1), (float)tu_uniform(-1, 1), (float)tu_uniform(-1, 1)};
        float origin[3] = {0, (float)b, 0};
        assert_int_equal(df_affine_rotation(m, axis, (float)tu_uniform(-max_angle, max_angle), origin), DF_OK);
        for (int i = 0; i < 3; ++i) m[4 * i + 3] += (float)tu_uniform(-0.05, 0.05);
        continue;
      }
      double r[9];
      tu_random_rotation(r);
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) m[4 * i + j] = (float)r[3 * i + j];
        m[4 * i + 3] = (float)tu_uniform(-0.5, 0.5);
      }
    }
  t->examples = malloc(sizeof(float) * EXAMPLES * t->n * 3);
  df_context *ref = tu_ref_ctx;
  df_skin_desc sd = {.vertex_count = t->n, .influences = 2, .joint_count = BONES,
                     .positions = DF_VIEW(t->mesh.positions, 3 * t->n), .joints = DF_VIEW(t->joints, 2 * t->n),
                     .weights = DF_VIEW(t->weights, 2 * t->n), .method = lbs ? DF_SKIN_LBS : DF_SKIN_DQS};
  df_skin *skin;
  assert_int_equal(df_skin_create(ref, &sd, &skin), DF_OK);
  for (int e = 0; e < EXAMPLES; ++e) {
    df_skin_input in = {DF_VIEW(t->mats + 12 * BONES * e, 12 * BONES)};
    df_skin_output out = {.positions = DF_VIEW_MUT(t->examples + 3 * t->n * e, 3 * t->n)};
    assert_int_equal(df_skin_run(skin, &in, &out), DF_OK);
  }
  df_skin_destroy(skin);
}

static void free_truth(truth *t) {
  df_mesh_free(&t->mesh);
  free(t->examples);
}

typedef struct fit {
  float transforms[EXAMPLES * 2 * BONES * 12];
  uint16_t joints[RINGS * SEGMENTS * 4];
  float weights[RINGS * SEGMENTS * 4];
  float heads[2 * BONES * 3], rms[EXAMPLES], max[EXAMPLES];
  df_fit_skin_report report;
} fit;

static void run_fit_iterations(df_context *ctx, const truth *t, fit *f, uint32_t bones, uint32_t influences,
                               uint32_t iterations) {
  df_fit_skin_desc d = {.vertex_count = t->n, .example_count = EXAMPLES, .rest = t->mesh.positions,
                        .examples = t->examples, .bones = bones, .influences = influences, .iterations = iterations};
  df_fit_skin_output o = {f->transforms, f->joints, f->weights, f->heads, f->rms, f->max};
  df_status st = df_fit_skin(ctx, &d, &o, &f->report);
  if (st) fail_msg("df_fit_skin: %s", df_last_error(ctx));
}
static void run_fit_with(df_context *ctx, const truth *t, fit *f, uint32_t bones, uint32_t influences) {
  run_fit_iterations(ctx, t, f, bones, influences, 60);
}
static void run_fit(df_context *ctx, const truth *t, fit *f) { run_fit_with(ctx, t, f, BONES, 2); }

static void test_recovers_lbs(void **state) {
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  (void)state;
  truth t;
  make_truth(&t, 1, 0);
  for (int c = 0; c < 2; ++c) {
    fit f;
    run_fit(ctxs[c], &t, &f);
    const df_fit_skin_report *r = &f.report;
    print_message("fit-skin exact LBS (%s): start %.3g, %u iterations, rms %.3g (%.2e of %.3g), max %.3g\n",
                  c ? "reference" : "opencl", r->initial_rms, r->iterations, r->rms, r->rms / r->extent, r->extent,
                  r->max);
    assert_true(r->rms / r->extent <= 1e-3); /* issue 17's target */
    assert_true(r->rms < r->initial_rms);
    assert_int_equal(r->empty_bones, 0);
    /* match each fitted bone to the true one whose motion it follows */
    int map[BONES];
    for (int b = 0; b < BONES; ++b) {
      double best = INFINITY;
      for (int g = 0; g < BONES; ++g) {
        double d = 0;
        for (int e = 0; e < EXAMPLES; ++e)
          for (int k = 0; k < 12; ++k) {
            double x = f.transforms[12 * (e * BONES + b) + k] - t.mats[12 * (e * BONES + g) + k];
            d += x * x;
          }
        if (d < best) best = d, map[b] = g;
      }
      assert_true(sqrt(best / (12.0 * EXAMPLES)) < 1e-2);
    }
    assert_true(map[0] != map[1] && map[1] != map[2] && map[0] != map[2]);
    /* weights, as dense rows over the true bones */
    double worst = 0;
    for (size_t i = 0; i < t.n; ++i) {
      double want[BONES] = {0}, got[BONES] = {0};
      for (int q = 0; q < 2; ++q) want[t.joints[2 * i + q]] += t.weights[2 * i + q];
      for (int q = 0; q < 2; ++q) got[map[f.joints[2 * i + q]]] += f.weights[2 * i + q];
      for (int b = 0; b < BONES; ++b) worst = tu_max(worst, fabs(want[b] - got[b]));
      assert_true(fabs(f.weights[2 * i] + f.weights[2 * i + 1] - 1) < 1e-5 && f.weights[2 * i + 1] >= 0);
    }
    print_message("fit-skin exact LBS: worst weight error %.3g\n", worst);
    assert_true(worst < 1e-2);
  }
  free_truth(&t);
}

/* DQS examples of the same rig (turns up to 60 degrees at each joint):
 * LBS cannot reproduce them, so the bar is the LBS of the true rig
 * itself; the fit, free to move bones and weights, must do better. */
static void test_non_lbs_examples(void **state) {
  (void)state;
  truth t;
  make_truth(&t, 0, 60 * M_PI / 180);
  double sq = 0;
  df_skin_desc sd = {.vertex_count = t.n, .influences = 2, .joint_count = BONES,
                     .positions = DF_VIEW(t.mesh.positions, 3 * t.n), .joints = DF_VIEW(t.joints, 2 * t.n),
                     .weights = DF_VIEW(t.weights, 2 * t.n)};
  df_skin *skin;
  float *posed = malloc(sizeof(float) * 3 * t.n);
  assert_int_equal(df_skin_create(tu_ref_ctx, &sd, &skin), DF_OK);
  for (int e = 0; e < EXAMPLES; ++e) {
    df_skin_input in = {DF_VIEW(t.mats + 12 * BONES * e, 12 * BONES)};
    df_skin_output out = {.positions = DF_VIEW_MUT(posed, 3 * t.n)};
    assert_int_equal(df_skin_run(skin, &in, &out), DF_OK);
    for (size_t i = 0; i < 3 * t.n; ++i) sq += pow(posed[i] - t.examples[3 * t.n * e + i], 2);
  }
  df_skin_destroy(skin);
  free(posed);
  double bar = sqrt(sq / ((double)t.n * EXAMPLES));
  fit f;
  run_fit_with(tu_cl_ctx, &t, &f, 2 * BONES, 4);
  const df_fit_skin_report *r = &f.report;
  print_message("fit-skin DQS examples, 6 bones: start %.3g, %u iterations, rms %.3g (%.2e of the extent), max %.3g; "
                "the true rig under LBS: %.3g\n",
                r->initial_rms, r->iterations, r->rms, r->rms / r->extent, r->max, bar);
  assert_true(r->rms < bar);
  assert_true(r->rms / r->extent < 5e-3);
  for (int e = 0; e < EXAMPLES; ++e) assert_true(f.rms[e] <= f.max[e] && f.max[e] <= (float)r->max);
  free_truth(&t);
}

static void test_threads_do_not_change_it(void **state) {
  (void)state;
  truth t;
  make_truth(&t, 1, 0);
  fit a, b;
  memset(&a, 0, sizeof a), memset(&b, 0, sizeof b); /* the arrays are longer than this fit fills */
  df_host_threads_set(1);
  run_fit(tu_ref_ctx, &t, &a);
  df_host_threads_set(3);
  run_fit(tu_ref_ctx, &t, &b);
  df_host_threads_set(0);
  assert_memory_equal(a.transforms, b.transforms, sizeof a.transforms);
  assert_memory_equal(a.joints, b.joints, sizeof a.joints);
  assert_memory_equal(a.weights, b.weights, sizeof a.weights);
  free_truth(&t);
}

/* The weight step and the error on the device (kernels/fitskin.cl, in
 * double, where the device has doubles) are the reference's computations:
 * the two backends' fits agree after 60 iterations to the rounding of the
 * weights, which both keep as floats between steps (a 1e-16 difference
 * can move one by a float ulp, 6e-8; seen over 7 seeds: weights to 1.2e-7,
 * transforms to 7.2e-7, solver rms to 1.5e-7 relative). A wrong kernel moves them apart by
 * far more; the final rms is each backend's LBS, compared at float's level. */
static void test_device_matches_reference(void **state) {
  (void)state;
  truth t;
  make_truth(&t, 0, 60 * M_PI / 180);
  fit a, b;
  memset(&a, 0, sizeof a), memset(&b, 0, sizeof b);
  const uint32_t its = tu_small() ? 6 : 60; /* DF_TEST_SMALL (Oclgrind's runs): the same kernels, fewer rounds */
  run_fit_iterations(tu_cl_ctx, &t, &a, 2 * BONES, 4, its);
  run_fit_iterations(tu_ref_ctx, &t, &b, 2 * BONES, 4, its);
  assert_false(b.report.on_device);
  if (!a.report.on_device) {
    free_truth(&t);
    print_message("fit-skin: this device has no doubles; the host ran both fits\n");
    skip();
  }
  assert_int_equal(a.report.iterations, b.report.iterations);
  size_t differ = 0;
  double wmax = 0, tmax = 0;
  for (size_t i = 0; i < 4 * t.n; ++i) {
    differ += a.joints[i] != b.joints[i];
    wmax = tu_max(wmax, fabs(a.weights[i] - b.weights[i]));
  }
  for (size_t i = 0; i < EXAMPLES * 2 * BONES * 12; ++i) tmax = tu_max(tmax, fabs(a.transforms[i] - b.transforms[i]));
  const double srel = fabs(a.report.solver_rms - b.report.solver_rms) / b.report.solver_rms;
  print_message("fit-skin device vs reference, %u iterations: %zu of %zu joint slots differ, weights to %.2g, "
                "transforms to %.2g, solver rms %.9g vs %.9g (%.2g relative)\n",
                a.report.iterations, differ, 4 * t.n, wmax, tmax, a.report.solver_rms, b.report.solver_rms, srel);
  assert_int_equal(differ, 0);
  assert_true(wmax < 1e-5 && tmax < 1e-5 && srel < 1e-6);
  assert_true(fabs(a.report.rms - b.report.rms) < 1e-5 * b.report.rms + 1e-6 * a.report.extent);
  /* examples larger than the device's largest buffer: the host's steps,
     the same fit as the reference's, not a failure */
  df_context *small = tu_context(DF_BACKEND_OPENCL, DF_CONTEXT_QUIET);
  dfcl_set_max_alloc(small->cl, 16384); /* the examples are 69 kB, the skin's arrays below 16 kB */
  fit h;
  memset(&h, 0, sizeof h);
  run_fit_iterations(small, &t, &h, 2 * BONES, 4, its);
  assert_false(h.report.on_device);
  assert_memory_equal(h.joints, b.joints, sizeof h.joints);
  assert_memory_equal(h.weights, b.weights, sizeof h.weights);
  df_context_destroy(small);
  free_truth(&t);
}

static void test_bad_input(void **state) {
  (void)state;
  truth t;
  make_truth(&t, 1, 0);
  fit f;
  df_fit_skin_desc d = {.vertex_count = t.n, .example_count = EXAMPLES, .rest = t.mesh.positions,
                        .examples = t.examples, .bones = BONES, .influences = 2};
  df_fit_skin_output o = {f.transforms, f.joints, f.weights, NULL, NULL, NULL};
  df_context *ctx = tu_ref_ctx;
  struct {
    df_fit_skin_desc d;
    df_status st;
    const char *message;
  } cases[] = {
      {d, DF_ERR_INVALID_ARGUMENT, "influences (1..8, at most the 3 bones)"},
      {d, DF_ERR_INVALID_ARGUMENT, "bones (1..1024"},
      {d, DF_ERR_INVALID_ARGUMENT, "0 examples"},
      {d, DF_ERR_INVALID_ARGUMENT, "candidates"},
  };
  cases[0].d.influences = 4;
  cases[1].d.bones = 0;
  cases[2].d.example_count = 0;
  cases[3].d.candidates = 40;
  for (size_t k = 0; k < sizeof cases / sizeof *cases; ++k) {
    assert_int_equal(df_fit_skin(ctx, &cases[k].d, &o, NULL), cases[k].st);
    if (!strstr(df_last_error(ctx), cases[k].message)) fail_msg("case %zu: %s", k, df_last_error(ctx));
  }
  t.examples[3 * t.n * 5 + 3 * 7 + 1] = NAN;
  assert_int_equal(df_fit_skin(ctx, &d, &o, NULL), DF_ERR_NON_FINITE);
  assert_non_null(strstr(df_last_error(ctx), "example 5 vertex 7 is not finite"));
  o.weights = NULL;
  assert_int_equal(df_fit_skin(ctx, &d, &o, NULL), DF_ERR_INVALID_ARGUMENT);
  free_truth(&t);
}

int main(void) {
  setenv("DF_POISON", "1", 1); /* device outputs filled with NaN before every kernel (cl/dfcl.h) */
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_recovers_lbs),
      cmocka_unit_test(test_non_lbs_examples),
      cmocka_unit_test(test_threads_do_not_change_it),
      cmocka_unit_test(test_device_matches_reference),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("fitskin", tests, tu_setup_both, tu_teardown_both);
}
