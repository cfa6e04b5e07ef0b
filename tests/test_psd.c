/* Pose-space deformation: each example pose reproduces SKIN(rest +
 * corrective) exactly (per-shape on both backends, per-vertex), the
 * per-shape weights are the unit vectors there, per-vertex correctives
 * follow only the drivers that move the vertex, and bad setups are
 * refused. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { RINGS = 12, SEGS = 8, J = 3 };

typedef struct fix {
  df_mesh tube;
  uint16_t joints[RINGS * SEGS * 2];
  float weights[RINGS * SEGS * 2];
  float *corr;
} fix;

/* rings 0..3 on joint 0 only, 4..7 on joint 1 only, 8..11 on joint 2, a
 * 50/50 blend at rings 3 and 8 */
static void make(fix *f, uint32_t K) {
  f->tube = tu_tube(RINGS, SEGS);
  for (uint32_t r = 0; r < RINGS; ++r)
    for (uint32_t s = 0; s < SEGS; ++s) {
      size_t v = (size_t)r * SEGS + s;
      uint16_t a = r < 4 ? 0 : r < 8 ? 1 : 2, b = r == 3 ? 1 : r == 8 ? 1 : a;
      float wa = (r == 3 || r == 8) ? 0.5f : 1.0f;
      f->joints[2 * v] = a, f->joints[2 * v + 1] = b == a ? (uint16_t)((a + 1) % J) : b;
      f->weights[2 * v] = wa, f->weights[2 * v + 1] = 1 - wa;
    }
  const size_t n = f->tube.vertex_count;
  f->corr = malloc(sizeof(float) * 3 * n * K);
  for (size_t i = 0; i < 3 * n * K; ++i) f->corr[i] = (float)tu_uniform(-0.05, 0.05);
}

static df_skin_desc skin_desc(fix *f) {
  const size_t n = f->tube.vertex_count;
  df_skin_desc d = {n, 2, J, {f->tube.positions, 12 * n, 0}, {NULL, 0, 0}, {NULL, 0, 0},
                    {f->joints, 4 * n, 0}, {f->weights, 8 * n, 0}, DF_SKIN_LBS, {NULL, 0, 0}};
  return d;
}

static void axis_quat(double ax, double ay, double az, double angle, float q[4]) {
  double l = sqrt(ax * ax + ay * ay + az * az), s = sin(angle / 2) / l;
  q[0] = (float)(ax * s), q[1] = (float)(ay * s), q[2] = (float)(az * s), q[3] = (float)cos(angle / 2);
}

/* SKIN(rest + corrective k) on the reference backend */
static void expected(fix *f, const float *corr_k, const float *mats, float *out) {
  const size_t n = f->tube.vertex_count;
  float *rest = malloc(12 * n);
  for (size_t i = 0; i < 3 * n; ++i) rest[i] = f->tube.positions[i] + corr_k[i];
  df_skin_desc d = skin_desc(f);
  d.positions.data = rest;
  df_skin *s;
  assert_int_equal(df_skin_create(tu_ref_ctx, &d, &s), DF_OK);
  df_skin_output o = {{out, 12 * n, 0}, {NULL, 0, 0}, {NULL, 0, 0}};
  assert_int_equal(df_skin_run(s, &(df_skin_input){DF_VIEW(mats, 12 * J)}, &o), DF_OK);
  df_skin_destroy(s);
  free(rest);
}

static double max_diff(const float *a, const float *b, size_t n, const uint8_t *mask) {
  double e = 0;
  for (size_t i = 0; i < n; ++i)
    if (!mask || mask[i / 3]) e = tu_max(e, fabs((double)a[i] - b[i]));
  return e;
}

static void test_examples_exact(void **state) {
  (void)state;
  const uint32_t K = 4, D = 2, drivers[2] = {1, 2};
  fix f;
  make(&f, K);
  const size_t n = f.tube.vertex_count;
  float rots[4 * 2 * 4];
  axis_quat(0, 0, 1, 0, rots + 0), axis_quat(0, 0, 1, 0, rots + 4);       /* rest */
  axis_quat(0, 0, 1, 1.0, rots + 8), axis_quat(0, 1, 0, 0.3, rots + 12);  /* joint 1 bent */
  axis_quat(0, 0, 1, 0.4, rots + 16), axis_quat(1, 0, 0, 0.8, rots + 20); /* joint 2 twisted */
  axis_quat(0, 0, 1, -0.7, rots + 24), axis_quat(1, 0, 1, 1.2, rots + 28);
  df_context *ctxs[2] = {tu_cl_ctx, tu_ref_ctx};
  for (int mode = 0; mode < 2; ++mode)
    for (int c = 0; c < 2; ++c) {
      df_psd_desc d = {skin_desc(&f), D, drivers, K, rots, f.corr, DF_RBF_GAUSSIAN, 0, 0, DF_RBF_TAIL_NONE, (df_psd_mode)mode};
      df_psd *p;
      assert_int_equal(df_psd_create(ctxs[c], &d, &p), DF_OK);
      float mats[12 * J], *got = tu_poisoned(3 * n), *want = malloc(12 * n), w[4];
      for (uint32_t k = 0; k < K; ++k) {
        tu_random_pose(mats, J, 0);
        assert_int_equal(df_psd_run(p, &(df_psd_input){DF_VIEW(rots + 8 * k, 4 * D), DF_VIEW(mats, sizeof mats / sizeof *mats)}, &(df_psd_output){DF_VIEW_MUT(got, 3 * n), {0}, DF_VIEW_MUT(w, sizeof w / sizeof *w)}), DF_OK);
        expected(&f, f.corr + 3 * n * k, mats, want);
        double e = max_diff(got, want, 3 * n, NULL);
        if (!(e < 2e-5)) fail_msg("mode %d backend %d example %u: %.3g from SKIN(rest + corrective)", mode, c, k, e);
        for (uint32_t l = 0; l < K && mode == 0; ++l) assert_true(fabs(w[l] - (l == k)) < 1e-5);
      }
      df_psd_info in;
      df_psd_get_info(p, &in);
      assert_true(in.shape > 0);
      if (mode == 1) {
        assert_int_equal(in.undriven_vertices, 3 * SEGS); /* rings 0..2: joint 0 only */
        assert_int_equal(in.ridged_vertices, 0);
      }
      df_psd_destroy(p);
      free(got), free(want);
    }
  df_mesh_free(&f.tube), free(f.corr);
}

/* Per-vertex: vertices bound to joint 1 alone follow joint 1's example
 * whatever joint 2 does; per-shape weights would mix. */
static void test_per_vertex_locality(void **state) {
  (void)state;
  const uint32_t K = 3, D = 2, drivers[2] = {1, 2};
  fix f;
  make(&f, K);
  const size_t n = f.tube.vertex_count;
  float rots[3 * 2 * 4];
  axis_quat(0, 0, 1, 0, rots + 0), axis_quat(0, 0, 1, 0, rots + 4);
  axis_quat(0, 0, 1, 0.9, rots + 8), axis_quat(1, 0, 0, 0.5, rots + 12);
  axis_quat(0, 0, 1, -0.6, rots + 16), axis_quat(1, 0, 0, -0.9, rots + 20);
  df_psd_desc d = {skin_desc(&f), D, drivers, K, rots, f.corr, DF_RBF_GAUSSIAN, 0, 0, DF_RBF_TAIL_NONE, DF_PSD_PER_VERTEX};
  df_psd *p;
  assert_int_equal(df_psd_create(tu_cl_ctx, &d, &p), DF_OK);
  uint8_t mask[RINGS * SEGS] = {0};
  for (size_t v = 4 * SEGS; v < 8 * SEGS; ++v) mask[v] = 1; /* rings 4..7: joint 1 only */
  float mats[12 * J], *got = malloc(12 * n), *want = malloc(12 * n), q[8];
  tu_random_pose(mats, J, 0);
  memcpy(q, rots + 8, 16);                  /* joint 1 at example 1 */
  axis_quat(0, 1, 0, 1.3, q + 4);           /* joint 2 nowhere near an example */
  assert_int_equal(df_psd_run(p, &(df_psd_input){DF_VIEW(q, sizeof q / sizeof *q), DF_VIEW(mats, sizeof mats / sizeof *mats)}, &(df_psd_output){DF_VIEW_MUT(got, 3 * n), {0}, {0}}), DF_OK);
  expected(&f, f.corr + 3 * n * 1, mats, want);
  double e = max_diff(got, want, 3 * n, mask);
  if (!(e < 2e-5)) fail_msg("per-vertex: joint-1 vertices %.3g from example 1's corrective", e);
  /* ... while per-shape blends all examples there */
  d.mode = DF_PSD_PER_SHAPE;
  df_psd *ps;
  assert_int_equal(df_psd_create(tu_cl_ctx, &d, &ps), DF_OK);
  assert_int_equal(df_psd_run(ps, &(df_psd_input){DF_VIEW(q, sizeof q / sizeof *q), DF_VIEW(mats, sizeof mats / sizeof *mats)}, &(df_psd_output){DF_VIEW_MUT(got, 3 * n), {0}, {0}}), DF_OK);
  assert_true(max_diff(got, want, 3 * n, mask) > 1e-3);
  df_psd_destroy(p), df_psd_destroy(ps);
  /* two examples that differ only in joint 1 are one point for the
     vertices of joint 2: their systems need the ridge, and say so */
  memcpy(rots + 12, rots + 4, 16);
  d.mode = DF_PSD_PER_VERTEX;
  assert_int_equal(df_psd_create(tu_cl_ctx, &d, &p), DF_OK);
  df_psd_info in;
  df_psd_get_info(p, &in);
  assert_int_equal(in.ridged_vertices, 3 * SEGS); /* rings 9..11: joint 2 only (ring 8 also sees joint 1) */
  df_psd_destroy(p);
  free(got), free(want);
  df_mesh_free(&f.tube), free(f.corr);
}

static void test_bad_input(void **state) {
  (void)state;
  const uint32_t K = 2;
  uint32_t drivers[6] = {1, 2, 0, 0, 0, 0};
  fix f;
  make(&f, K);
  float rots[2 * 2 * 4];
  axis_quat(0, 0, 1, 0.5, rots), axis_quat(0, 0, 1, 0.1, rots + 4);
  memcpy(rots + 8, rots, 32); /* the same pose twice */
  df_psd_desc d = {skin_desc(&f), 2, drivers, K, rots, f.corr, DF_RBF_GAUSSIAN, 0, 0, DF_RBF_TAIL_NONE, DF_PSD_PER_SHAPE};
  df_psd *p = NULL;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "coincide"));
  axis_quat(1, 0, 0, 0.5, rots + 8);
  drivers[1] = 3;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "driver 1 is joint 3"));
  drivers[1] = 1;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_INVALID_ARGUMENT);
  assert_non_null(strstr(df_last_error(tu_ref_ctx), "drivers 0 and 1 are both joint 1"));
  drivers[1] = 2;
  float keep = rots[3];
  rots[0] = rots[1] = rots[2] = rots[3] = 0;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_INVALID_ARGUMENT);
  rots[3] = keep;
  axis_quat(0, 0, 1, 0.5, rots);
  f.corr[17] = NAN;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_NON_FINITE);
  f.corr[17] = 0;
  d.driver_count = 6;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_UNSUPPORTED);
  d.driver_count = 2, d.mode = DF_PSD_PER_VERTEX, d.kernel = DF_RBF_POLYHARMONIC, d.power = 3;
  assert_int_equal(df_psd_create(tu_ref_ctx, &d, &p), DF_ERR_UNSUPPORTED);
  d.mode = DF_PSD_PER_SHAPE, d.kernel = DF_RBF_GAUSSIAN;
  assert_int_equal(df_psd_create(tu_cl_ctx, &d, &p), DF_OK);
  float q[8] = {0, 0, 0, 0, 0, 0, 0, 1}, mats[36] = {0}, *out = tu_poisoned(3 * f.tube.vertex_count);
  assert_int_equal(df_psd_run(p, &(df_psd_input){DF_VIEW(q, sizeof q / sizeof *q), DF_VIEW(mats, sizeof mats / sizeof *mats)}, &(df_psd_output){DF_VIEW_MUT(out, 3 * f.tube.vertex_count), {0}, {0}}), DF_ERR_INVALID_ARGUMENT); /* zero quaternion */
  assert_true(isnan(out[0]));
  df_psd_destroy(p);
  free(out);
  df_mesh_free(&f.tube), free(f.corr);
}

int main(void) {
  setenv("DF_POISON", "1", 1);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_examples_exact),
      cmocka_unit_test(test_per_vertex_locality),
      cmocka_unit_test(test_bad_input),
  };
  return TU_RUN_GROUP("psd", tests, tu_setup_both, tu_teardown_both);
}
